"""Generator of sessions with ground truth: a rendered person in a room, seen by ToF and stereo.

Data flow: subject and movement (``voodoo_cli.motion``) -> placed motion -> per frame the body
mesh (:mod:`body`) in the room (:mod:`room`) -> ray casting of the sensor head's cameras
(:mod:`cameras`, :mod:`render`, textures in :mod:`surface`) -> a :class:`render.RenderedFrame`
-> a session file (:mod:`generate`, through ``voodoo_cli.recording.writer``).

The default set draws its placement from (movement, subject, seed); the wide set (:mod:`wide`)
and the hand-made test scenes (:mod:`scenarios`) spell each sequence out as a
:class:`plan.SequencePlan` (sensor head, camera, room, people, start pose) that
:func:`generate.prepare_planned` renders the same way.
"""
