"""Speed measurements behind ``deepmotion bench``: medians of repeated runs, never assertions."""
