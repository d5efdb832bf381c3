"""The closed loop under the distributed controller of eq. controller, its Jacobian and the integrator."""
