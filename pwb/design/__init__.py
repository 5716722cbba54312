"""The light-layout designer: evaluate, compare and search rigs (``pwb design``).

Stage: design tools, off the live pipeline. A designer's question - is rig B better than
rig A, where on the desk, for which objects, at what cost - is answered from:

- :mod:`~pwb.design.objects`: the designer's object set (meshes of ``scenes/objects/``) and
  seeded random poses anywhere they fit on the desk;
- :mod:`~pwb.design.truth`: exact shadows and silhouettes of those meshes (the floor's
  input; the pipeline never uses this module);
- :mod:`~pwb.design.floor`: the floor (hull of exact shadows) scored as the paper's Table 1,
  and the blind-spot cap over flat tops;
- :mod:`~pwb.design.coverage`, :mod:`~pwb.design.pointing`, :mod:`~pwb.design.cost`: desk
  coverage, pointing coverage and the cost of a layout;
- :mod:`~pwb.design.rendered`: the pipeline error through the twin (backend seam);
- :mod:`~pwb.design.evaluate`: one rig's evaluation from those units of work;
- :mod:`~pwb.design.engines`: a local process pool or Ray running the units;
- :mod:`~pwb.design.spec`, :mod:`~pwb.design.sweep`: sweep specs and the search;
- :mod:`~pwb.design.report`, :mod:`~pwb.design.figures`: results.json, PNGs, report.html.

Every unit of work is a pure function of (rig, object, pose, seed): the same inputs give
the same numbers on any engine. Nothing here imports :mod:`pwb.cli`, ``twin`` or
``drivers``.
"""
