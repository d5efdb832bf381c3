# A quote that is never closed is reported at the quote, not at the end of the file.
scenario: {name: unterminated_quote}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (x[1] >= 1)   # E:11 yaml-syntax



