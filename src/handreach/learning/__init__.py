"""The paper's learner: training (``training``), its run folder and checkpoint (``runs``), the
learned network as a reacher (``policy``), and the evaluation files written beside a run
(``evaluation_files``)."""
