"""MJCF models shipped with hill_mj, each an ``.xml`` beside the ``.py`` that loads and edits it."""
