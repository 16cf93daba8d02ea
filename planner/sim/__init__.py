"""The replay simulation of method §10: scenes, the simulation loop, metrics and the rerun viewer.

``scenes`` (the synthetic sidewalk, the BIWI Hotel replay, the static Hotel map), ``simulation``
(one run: ``RunConfig``, ``simulate``), ``metrics`` (the social-navigation metrics of a run) and
``viewer`` (``RerunViewer``, an observer of a run). The command line is ``planner.app``.
"""
