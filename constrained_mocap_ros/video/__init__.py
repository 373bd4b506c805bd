"""Video files and image folders as frame sources stamped by video time, and their ingest into
a rosbag2 (``constrained-mocap ingest``); no ROS import.

A frame's stamp is its *video time*: the container's presentation timestamp where the file has
one (``cv2.CAP_PROP_POS_MSEC``), else frame index / frame rate; never the wall clock of the
machine that reads it.
"""
from __future__ import annotations

from .errors import VideoError
from .ingest import DEFAULT_START_NS, IngestResult, camera_for_video, ingest_videos
from .reader import IMAGE_SUFFIXES, FrameReader, SourceInfo, VideoFrame, open_frames, video_time_ns

__all__ = [
    'DEFAULT_START_NS',
    'IMAGE_SUFFIXES',
    'FrameReader',
    'IngestResult',
    'SourceInfo',
    'VideoError',
    'VideoFrame',
    'camera_for_video',
    'ingest_videos',
    'open_frames',
    'video_time_ns',
]
