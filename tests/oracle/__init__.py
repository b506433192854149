"""The independent oracle of the product's laws: the vectorised numpy model as it stood before the
laws were unified into the compiled `swarmd.core` (scipy's cKDTree for the radius graph and the
reunion search, min-label propagation and scikit-learn's DBSCAN for the clusters).

It lives in the tests, not in the package: the product has one definition of each law and this
is the slow, differently written second one that checks it (tests/unit/test_oracle_*.py). It
imports nothing of the product but its parameter dataclasses (`swarmd.core.params`, read by
field name) and mode codes (`swarmd.core.modes`); `tests/unit/test_oracle_independence.py`
keeps it so.
"""
