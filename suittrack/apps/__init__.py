"""The library's thin Hydra apps, one per console script: each parses its config (``suittrack/configs/<app>.yaml``),
calls the library and reports. :mod:`.track` (``suittrack-track``), :mod:`.acquire` (``suittrack-acquire``),
:mod:`.export` (``suittrack-export``), :mod:`.view` (``suittrack-view``), :mod:`.calibrate`
(``suittrack-calibrate``)."""
