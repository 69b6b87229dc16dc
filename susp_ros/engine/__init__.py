"""The engine: one compiled control period (:mod:`.period`) and the closed loops built on it
(:mod:`.simulate`, :mod:`.fastloop`), and named runs (:mod:`.experiment`). It stands above
:mod:`susp_ros.model` (the model) and :mod:`susp_ros.control` (the laws); neither imports it."""
