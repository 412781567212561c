"""MuGIL: MDT with mixed-granularity language sampling and the subtask-aware loss."""
