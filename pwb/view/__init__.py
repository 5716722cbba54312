"""Telepresence (paper section 9): the desk mirrored live in a web browser.

Stage: output, a second client of the pipeline beside TUIO. A remote co-worker opens a
page served by pwb and sees a 3D model of the workbench: the desk to scale with the mode,
each tracked object as its library footprint (or its reconstructed mesh once announced)
at its place and angle, labelled with its class, the cursor on the desk, the pointing ray
in red from the fingertip, untagged blobs as outlines.

- :mod:`pwb.view.protocol`: the JSON messages the page reads (the one place their shape
  is written down) and the footprint polygons of the object library;
- :mod:`pwb.view.state`: the desk as the viewer knows it, fed either by the live loop's
  results (:class:`~pwb.view.state.DeskState`) or by TUIO datagrams from any source
  (:class:`~pwb.view.state.TuioFeed`);
- :mod:`pwb.view.server`: the HTTP + WebSocket server (one port, a background thread):
  the page and its files, the meshes as glTF, the live feed; safe by default, with the
  checks (token, host, origin, the table of files served) in :mod:`pwb.view.access`;
- ``static/``: the page (``index.html``, ``view.js``); three.js is installed into
  ``static/vendor/three`` by ``scripts/setup.sh`` from the npm registry (pinned).

Nothing here imports :mod:`pwb.cli`; the command line (``pwb view``, ``pwb run --view``)
drives it.
"""
