"""The ``deepmotion`` command line."""
