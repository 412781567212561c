"""Speed measurements against upstream LIBERO."""
