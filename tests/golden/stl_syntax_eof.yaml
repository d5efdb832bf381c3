# The task ends after 'and': the caret sits at the end of the string.
scenario: {name: stl_syntax_eof}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (abs(x[1] - 1) <= 1 and"   # E:43 stl-syntax
