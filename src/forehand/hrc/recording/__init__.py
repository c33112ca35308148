"""Session recordings of the real cell (or of the loop in simulation): MCAP with Foxglove schemas.

:class:`~forehand.hrc.recording.writer.SessionRecorder` writes one file per session (camera
frames, hand reports, forecasts, plans, the robot's state and commands, supervisor events,
latencies); :class:`~forehand.hrc.recording.reader.SessionReader` reads it back exactly.
:mod:`~forehand.hrc.recording.render` renders a session as a video (``forehand sim replay
session.mcap``); :mod:`~forehand.hrc.recording.fhp_from_recording` and
:mod:`~forehand.hrc.recording.tracks_from_recording` turn a session into training data for the
video and the track forecasters (``forehand fhp from-recording``).
"""
