# A room heated towards 53 degC with a heater at T_h = 55: g = alpha_h (T_h - T) vanishes at
# T = T_h, and the funnel's region {rho >= rho_max - gamma_0} lets T reach it.
scenario: {name: singular_input_region}
parameters: {alpha: 0.05, alpha_e: 0.008, alpha_h: 0.12, T_e: -20, T_h: 55}
agents:
  - name: room
    ids: 1
    state: {T: 1}
    dynamics: {model: thermal_room}
    initial: {T: 50}
    task: "F[0,10] (|T[1] - 53| <= 1)"   # W:11 singular-input-region
