# A scenario that lists where it departs from the paper's text: each entry is a note.
scenario:
  name: paper_departure
  departures:
    - {paper: roomi, note: "the rooms exchange heat with d = 0.8 alpha, eq. room has alpha"}   # N:7 paper-departure
    - paper: room                                                                              # N:7 paper-departure
      note: "the valve nu_i is stated in [0, 1] and left unbounded here"
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (abs(x[1] - 2) <= 1)"
