"""The face domain shared by plugins: the generic head model, landmark sets, MPEG-4 tables."""
