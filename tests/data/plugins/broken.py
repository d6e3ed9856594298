"""A plugin that fails at import, as one does when a studio library is missing."""
raise ImportError("studio library 'libfx' is missing")
