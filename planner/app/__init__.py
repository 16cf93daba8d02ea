"""The applications on top of the planner and the simulation: the ``hrnav`` command line
(``cli``), the experiment runner (``experiment``), the paper's figures (``figures``) and the
planner benchmark (``bench``)."""
