"""The paper's simulator beside Drake: the same contact tests and the same gaits, replayed under
the same clock PD, in Jiminy (its own environment, `make jiminy`) and in Drake.

`request` writes what both sides run from a library and `terms.toml`; `jiminy_worker` runs the
Jiminy side (it imports only numpy, jiminy_py and the pure-numpy Bezier evaluator); `drake_side`
runs the Drake side; `metrics` measures both sides' logs with one set of functions; `report`
writes the tables and figures.
"""
