"""What a run gives a reader: the paper's figures (``figures``: data apart from drawing) and
the report of a run (``report``)."""
