"""Services: the add-on's logic behind the operators and panels (MPFB2-style split).

Operators and panels stay thin: they read ``scene.gait_character``, call one service function
and report its result.  Services glue Blender data to ``gait_core`` / ``blend_assets``, which
hold the actual methods; see :mod:`.core` for how those are found (vendored inside the
installed extension, top-level packages in a repository run).  Nothing here is imported at
register time except what the panels need for drawing (stdlib only), so cv2 / scipy / cvxpy
load on first use.
"""
