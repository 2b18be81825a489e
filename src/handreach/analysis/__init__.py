"""Measuring reaches: one movement's metrics and the human-like rules (``metrics``), many
reaches into rows and a summary (``evaluation``), the ``Reacher`` interface every learner's
policy shares and its ``Reach`` (``reach``), and the columnar ``Table`` of results (``table``).
Nothing here knows how a policy was learned or where its folder is."""
