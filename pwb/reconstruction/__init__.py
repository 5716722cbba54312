"""3D reconstruction from shadows (paper section 7): capture, polygons, cones, hull, export.

Data flow: :mod:`capture` switches each ceiling light in turn and grabs a checked frame;
:mod:`polygons` turns each frame into a shadow polygon on the desk; :mod:`lights_calib`
refines the lights' positions from a calibration rod's shadows; :mod:`cones` and :mod:`hull`
intersect the view cones into a watertight mesh; :mod:`side` adds the side camera's
silhouette cone; :mod:`export` writes it; :mod:`evaluation` measures it (Metro distances).
"""
