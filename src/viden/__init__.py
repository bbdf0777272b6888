"""ViDEN: embodiment-agnostic navigation policies trained with visual demonstrations."""

__version__ = "0.1.0"
