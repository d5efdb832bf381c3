"""From a validated scenario to the frozen, picklable plan: families, layout, selectors, lowering, dynamics models."""
