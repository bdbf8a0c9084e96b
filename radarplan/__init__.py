"""radarplan: tactical trajectory planning for low-observable aircraft against radar networks."""

__version__ = "0.1.0"
