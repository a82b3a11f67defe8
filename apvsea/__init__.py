"""The application: the coupled APVSEA system (plant + supervisor FMUs and their wiring),
the paper's scenarios, runs with their summaries and figures, campaigns, regression
references and the ``apvsea`` command line.  The top layer: it imports every package below
(``common``, ``plant_model``, ``rfdi_fmu``, ``cosim``, ``fmus``, ``discrepancy``)."""
