"""``squidflow explore``: a live web app over the library (Bokeh server).

- :mod:`.live` – checked parameters, one :func:`squidflow.simulate` run and the
  frames of its animation (no web code);
- :mod:`.study` – a results folder read safely and turned into tables;
- :mod:`.app` – the Bokeh documents and the server (``bokeh`` is the optional
  extra ``explore``).

See docs/explore.md.
"""

from .live import Explorer, InputError, check_choice, check_value, motility_ranges
from .study import ResultsFolder

__all__ = ["Explorer", "InputError", "ResultsFolder", "check_choice", "check_value", "motility_ranges"]
