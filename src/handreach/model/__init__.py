"""The model of the task, in plain Python over the core: the arm (``arm``), the sensor
(``sensor``), the one rule of a start/target pair and the Fig. 3 pairs (``pairs``), and the
numpy oracle of a learning step (``reference``)."""
