"""The experiments of Sec. 5: each a function returning a result object; the CLI writes the files.

- ``drift`` (Sec. 5.3, Fig. 10-11): explore a scenario's route, error against ground truth,
  loop closure.
- ``spacing`` (Sec. 5.2, Fig. 9): the same for several grid spacings, with noise sensitivity.
- ``generalise``: the drift experiment once in each of many generated worlds (``sim.generate``).
- ``common``: the shared run helper (explore a route with a Navigator, record truth and estimates).
"""
