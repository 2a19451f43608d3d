"""Many people, a character each: the whole chain (``make``) in batch, locally or on a Dask cluster.

``python -m addon.batch visitors/ --out characters/`` makes, for every person folder in
``visitors/`` (``side.<video>``, optional ``front.<video>`` and ``camera.json``; the layout
of ``gait_core.batch.walk_from_folder``) or every row of a manifest, ``characters/<person>/``
with the features, sheet, blend rates, ``.blend``, preview and glTF, then
``characters/report.json`` and ``report.html``.

Each person is one ``python -m addon.cli make`` in a fresh bpy process (bpy is not
fork-safe, and a crash costs that person only), run by a local pool or, with
``scheduler="tcp://host:port"``, by the workers of a Dask cluster: the same job function
either way.  Re-runs skip people whose outputs are complete and whose inputs, options and
versions hash as before (``<person>/batch.json``); outputs appear all at once (made in a
temporary folder inside OUT, renamed into place).  Its modules never import bpy, and what a
Dask worker runs (``_job.run_person``, sent by value) needs nothing of the repository's but
the subprocess's own paths; only ``_blender`` runs inside Blender.  (Importing the ``addon``
package itself loads bpy today: its ``__init__`` imports the UI classes.)
"""
from ._inputs import BatchInputError, Person, people_from_manifest, person_from_folder
from ._run import ChainOptions, run_batch

__all__ = ["run_batch", "ChainOptions", "Person", "person_from_folder", "people_from_manifest",
           "BatchInputError"]
