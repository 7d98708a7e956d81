"""seeprobe: declared measurement experiments on robots and motion platforms."""

__version__ = "0.1.0"
