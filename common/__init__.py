"""The bottom layer: names every package shares (:mod:`common.names`) and the FMI table
mixin of our pythonfmu slaves (:mod:`common.slave_table`).  Imports nothing of ours."""
