"""What a run looks like: figures, tables, the browser playback and the report page.

- :mod:`.plots`: the figures of a run (tracking, errors, estimates, inputs, learning).
- :mod:`.tables`: the metrics as text tables.
- :mod:`.playback`: a run as one self-contained Meshcat HTML file.
- :mod:`.live`: a Meshcat server on 127.0.0.1 and a viewer a simulation draws into.
- :mod:`.report`: ``report.html``, one page per results folder.

Imported on their own (``from dobac_pin.viz import plots``): they pull matplotlib and
Meshcat, which ``import dobac_pin`` does not.
"""
