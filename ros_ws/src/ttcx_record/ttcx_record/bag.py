"""rosbag2 bags in MCAP storage for TTC-X topics (no rclpy): the typestore with our own
``ttcx_msgs`` types, the topics and their QoS kinds, a writer with a chosen chunk size, a reader,
and recovery of a bag whose recorder was killed.

Bags are written by the ``rosbags`` library (rosbag2 version 9: ``metadata.yaml`` + one
``<bag>.mcap``, ros2 profile, CDR), so ``ros2 bag info/play`` on a full ROS install read them.
Messages are stored as the CDR bytes that arrived over DDS (the same bytes rclpy's
``serialize_message`` gives), timestamped with the recorder's receive time.

MCAP keeps messages in chunks; a chunk reaches the file when it is closed (``chunk_size`` bytes,
or ``flush()``). A recorder killed by SIGKILL leaves a file without summary or footer and no
``metadata.yaml``: ``recover_bag`` keeps every complete record, so what is lost is the chunk that
was still in memory (the rosbag2 MCAP guarantee), and what remains is a prefix of the recording.
"""

from collections import Counter
from dataclasses import dataclass, field
import os
from pathlib import Path
import shutil
import struct
from typing import Dict, Iterator, List, Optional, Sequence, Tuple

from ttcx_core import names

MCAP_MAGIC = b'\x89MCAP0\r\n'
OP_HEADER, OP_FOOTER, OP_CHUNK, OP_DATA_END = 0x01, 0x02, 0x06, 0x0F
DEFAULT_CHUNK_SIZE = 1 << 20  # bytes of messages per MCAP chunk (rosbag2's MCAP default: 768 KiB)

# The QoS kinds a bag records (ttcx_core.names.QOS_KINDS; the node maps them to rclpy profiles).
QOS_KINDS = ('latched', 'step', 'default')
# Every topic of the graph, its type and QoS kind.
TOPICS: Dict[str, Tuple[str, str]] = {
    names.TOPIC_NETWORK: ('ttcx_msgs/msg/NetworkDescription', 'latched'),
    names.TOPIC_OBSERVATIONS: ('ttcx_msgs/msg/CameraObservation', 'step'),
    names.TOPIC_GROUND_TRUTH: ('ttcx_msgs/msg/LinkState', 'step'),
    names.TOPIC_FUSED_STATE: ('ttcx_msgs/msg/LinkState', 'step'),
    names.TOPIC_FORECAST: ('ttcx_msgs/msg/LinkForecast', 'step'),
    names.TOPIC_CAMERA_ACTIONS: ('ttcx_msgs/msg/CameraAction', 'step'),
    names.TOPIC_CAMERA_STATES: ('ttcx_msgs/msg/CameraState', 'step'),
    names.TOPIC_ROUTE: ('ttcx_msgs/msg/RouteRecommendation', 'default'),
    names.TOPIC_CLOCK: ('rosgraph_msgs/msg/Clock', 'default'),
}
# What a replay feeds a fresh predictor and controllers with (their own outputs are left out).
INPUT_TOPICS = (names.TOPIC_NETWORK, names.TOPIC_OBSERVATIONS, names.TOPIC_GROUND_TRUTH,
                names.TOPIC_CAMERA_ACTIONS, names.TOPIC_CAMERA_STATES, names.TOPIC_CLOCK)


class BagError(Exception):
    """A bag that cannot be written, read or recovered; the message says why."""


def normalize_type(msgtype: str) -> str:
    """'ttcx_msgs/LinkState' or 'ttcx_msgs/msg/LinkState' -> 'ttcx_msgs/msg/LinkState'."""
    parts = msgtype.split('/')
    if len(parts) == 2:
        return f'{parts[0]}/msg/{parts[1]}'
    return msgtype


def msg_dirs(packages: Sequence[str] = ('ttcx_msgs',)) -> List[Path]:
    """The installed ``share/<pkg>/msg`` folders (AMENT_PREFIX_PATH), for the typestore."""
    out = []
    for pkg in packages:
        for prefix in filter(None, os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)):
            d = Path(prefix) / 'share' / pkg / 'msg'
            if d.is_dir():
                out.append(d)
                break
    return out


def make_typestore(extra_msg_dirs: Sequence[Path] = ()):
    """The ROS 2 Jazzy typestore plus every ``.msg`` of ``ttcx_msgs`` (read from its installed
    share folder at run time) and of ``extra_msg_dirs`` (folders ``<pkg>/msg/*.msg``)."""
    from rosbags.typesys import get_types_from_msg, get_typestore, Stores
    store = get_typestore(Stores.ROS2_JAZZY)
    dirs = [Path(d) for d in (*msg_dirs(), *extra_msg_dirs)]
    if not any(d.parent.name == 'ttcx_msgs' for d in dirs):
        raise BagError('ttcx_msgs message files not found (share/ttcx_msgs/msg on '
                       'AMENT_PREFIX_PATH): run in the TTC-X environment (scripts/env.sh)')
    types = {}
    for d in dirs:
        for f in sorted(d.glob('*.msg')):
            types.update(get_types_from_msg(f.read_text(), f'{d.parent.name}/msg/{f.stem}'))
    store.register(types)
    return store


def knows(store, msgtype: str) -> bool:
    return normalize_type(msgtype) in store.fielddefs


def rosbags_qos(kind: str):
    """The offered QoS profile written into the bag for a QoS kind (standard tools replay it)."""
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                    QosReliability, QosTime)
    if kind not in QOS_KINDS:
        raise BagError(f'unknown QoS kind {kind!r} (one of {", ".join(QOS_KINDS)})')
    k = names.QOS_KINDS[kind]
    durability = QosDurability.TRANSIENT_LOCAL if k.transient_local else QosDurability.VOLATILE
    reliability = QosReliability.RELIABLE if k.reliable else QosReliability.BEST_EFFORT
    zero = QosTime(0, 0)
    return Qos(QosHistory.KEEP_LAST, k.depth, reliability, durability, zero, zero,
               QosLiveliness.AUTOMATIC, zero, False)


def qos_kind_of(topic: str, offered=()) -> str:
    """Our kind for a known topic, else from a recorded offered profile (transient local ->
    step), else default."""
    if topic in TOPICS:
        return TOPICS[topic][1]
    for q in offered:
        if getattr(getattr(q, 'durability', None), 'name', '') == 'TRANSIENT_LOCAL':
            return 'step'
    return 'default'


class BagWriter:
    """A rosbag2 bag in MCAP storage, written message by message with ``chunk_size``-byte
    chunks; ``flush()`` puts the pending chunk on disk now.

    :param path: the bag folder (must not exist)
    :param store: typestore (``make_typestore()``)
    :param chunk_size: bytes of messages per chunk: at most this much is lost on a SIGKILL
    """

    def __init__(self, path, store, chunk_size: int = DEFAULT_CHUNK_SIZE):
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.rosbag2.errors import WriterError
        self.path = Path(path)
        if self.path.exists():
            raise BagError(f'{self.path} exists: a bag is never overwritten')
        if chunk_size < 1:
            raise BagError(f'chunk_size must be >= 1 byte, not {chunk_size}')
        self.store = store
        self.chunk_size = int(chunk_size)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        try:
            self._writer.open()
        except (WriterError, OSError) as e:
            raise BagError(f'cannot create bag {self.path}: {e}') from e
        # rosbags closes a chunk at 1 MiB and leaves it in a buffered file; the chunk size is
        # chosen here through its MCAP storage (rosbags pinned in requirements/stack.txt)
        st = self._writer.storage
        self._storage = st if hasattr(st, 'close_chunk') and hasattr(st, 'chunk') else None
        self.connections = {}
        self.counts: Counter = Counter()
        self.chunks_closed = 0
        self.closed = False

    def add_topic(self, topic: str, msgtype: str, qos_kind: str = 'default'):
        msgtype = normalize_type(msgtype)
        if topic in self.connections:
            return
        if not knows(self.store, msgtype):
            raise BagError(f'topic {topic}: message type {msgtype} is not in the typestore '
                           '(add its .msg folder)')
        self.connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=self.store, offered_qos_profiles=[rosbags_qos(qos_kind)])

    def write(self, topic: str, t_ns: int, data: bytes):
        self._writer.write(self.connections[topic], int(t_ns), data)
        self.counts[topic] += 1
        st = self._storage
        if st is not None and st.chunk.bio.tell() >= self.chunk_size:
            self.flush()

    def pending_bytes(self) -> int:
        return self._storage.chunk.bio.tell() if self._storage is not None else 0

    def flush(self):
        """Close the pending chunk (if it holds anything) and hand it to the OS."""
        st = self._storage
        if st is None or self.closed:
            return
        if st.chunk.bio.tell():
            st.close_chunk()
            self.chunks_closed += 1
        st.bio.flush()

    def close(self):
        """Write the MCAP summary and metadata.yaml (a complete bag)."""
        if not self.closed:
            self.closed = True
            self._writer.close()


@dataclass
class BagInfo:
    path: Path
    storage: str
    topics: Dict[str, Tuple[str, int]]  # topic -> (type, message count)
    message_count: int
    start_ns: int
    end_ns: int

    @property
    def duration_s(self) -> float:
        return max(0, self.end_ns - self.start_ns) / 1e9


def _bag_dir(path) -> Path:
    p = Path(path)
    if p.is_file() and p.suffix == '.mcap':
        p = p.parent
    if not p.exists():
        raise BagError(f'{p}: no such bag')
    if not p.is_dir():
        raise BagError(f'{p} is not a rosbag2 bag (a bag is a folder with metadata.yaml)')
    return p


class BagReader:
    """Read a complete bag: ``info``, ``messages(topics)`` -> (topic, t_ns, raw CDR, type),
    ``decode(raw, type)``. An unfinished bag (recorder killed) is refused with the command that
    recovers it."""

    def __init__(self, path, store=None):
        from rosbags.rosbag2 import Reader
        from rosbags.rosbag2.errors import ReaderError
        self.path = _bag_dir(path)
        self.store = store if store is not None else make_typestore()
        if not (self.path / 'metadata.yaml').is_file():
            if list(self.path.glob('*.mcap')):
                raise BagError(f'{self.path} has no metadata.yaml: an unfinished recording '
                               f'(recorder killed?); recover it with: python -m ttcx_record.cli '
                               f'reindex {self.path}')
            raise BagError(f'{self.path} is not a rosbag2 bag (no metadata.yaml, no .mcap)')
        try:
            self._reader = Reader(self.path)
            self._reader.open()
        except (ReaderError, OSError, KeyError, ValueError, TypeError) as e:
            hint = (f'; if the recorder was killed: python -m ttcx_record.cli reindex '
                    f'{self.path}') if 'magic' in str(e).lower() else ''
            raise BagError(f'{self.path}: not a readable rosbag2 bag: {e}{hint}') from e
        counts: Counter = Counter()
        types = {}
        for c in self._reader.connections:
            counts[c.topic] += c.msgcount
            types[c.topic] = c.msgtype
        plugins = getattr(self._reader.storage, 'storages', [])
        storage = 'mcap' if any(type(x).__name__ == 'McapReader' for x in plugins) else 'sqlite3'
        self.info = BagInfo(self.path, storage,
                            {t: (types[t], counts[t]) for t in sorted(types)},
                            self._reader.message_count, self._reader.start_time,
                            self._reader.end_time)

    def connections_of(self, topic: str):
        return [c for c in self._reader.connections if c.topic == topic]

    def messages(self, topics: Optional[Sequence[str]] = None
                 ) -> Iterator[Tuple[str, int, bytes, str]]:
        from rosbags.rosbag2.errors import ReaderError
        conns = [c for c in self._reader.connections if topics is None or c.topic in topics]
        if not conns:
            return
        try:
            for c, t_ns, raw in self._reader.messages(connections=conns):
                yield c.topic, t_ns, bytes(raw), c.msgtype
        except (ReaderError, OSError) as e:
            raise BagError(f'{self.path}: damaged bag: {e}') from e

    def decode(self, raw: bytes, msgtype: str):
        if not knows(self.store, msgtype):
            raise BagError(f'message type {msgtype} is not in the typestore')
        return self.store.deserialize_cdr(raw, msgtype)

    def close(self):
        self._reader.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


# -- recovery --------------------------------------------------------------------------------

@dataclass
class ScanResult:
    complete_end: int  # offset just after the last complete record
    size: int  # file size
    chunks: int  # complete chunk records
    has_footer: bool
    records: Counter = field(default_factory=Counter)


def scan_mcap(path: Path) -> ScanResult:
    """Walk an MCAP file record by record (opcode, uint64 length, body) and find where the
    complete records end; raise BagError when it is not an MCAP ros2 file at all."""
    size = path.stat().st_size
    with open(path, 'rb') as f:
        if f.read(8) != MCAP_MAGIC:
            raise BagError(f'{path} is not an MCAP file (bad magic)')
        pos, chunks, footer = 8, 0, False
        records: Counter = Counter()
        first = True
        while pos + 9 <= size:
            head = f.read(9)
            op, length = head[0], struct.unpack('<Q', head[1:9])[0]
            if op == 0 or op > 0x0F or pos + 9 + length > size:
                break  # a torn record (or garbage after a kill): the complete ones end here
            if first and op != OP_HEADER:
                raise BagError(f'{path}: no MCAP header record')
            if first:
                body = f.read(length)
                profile_len = struct.unpack('<I', body[:4])[0]
                if body[4:4 + profile_len] != b'ros2':
                    raise BagError(f'{path}: MCAP profile is not ros2')
            else:
                f.seek(length, 1)
            first = False
            pos += 9 + length
            records[op] += 1
            chunks += op == OP_CHUNK
            if op == OP_FOOTER:
                footer = True
                break
        return ScanResult(pos, size, chunks, footer, records)


@dataclass
class RecoveryReport:
    path: Path
    action: str  # 'intact' | 'recovered'
    messages: Dict[str, int]
    chunks: int
    dropped_bytes: int  # bytes after the last complete record (the torn tail)


def recover_bag(path, store=None) -> RecoveryReport:
    """Make a bag readable again after its recorder died (like ``ros2 bag reindex``, which
    re-creates metadata.yaml): keep every complete MCAP record of the unfinished file, rewrite
    them as a complete bag (summary, footer, metadata.yaml) in place, and keep the original
    file under ``<bag>/unfinished/``. A complete bag is left alone."""
    from rosbags.rosbag2.errors import ReaderError
    from rosbags.rosbag2.storage_mcap import McapReader
    bag = _bag_dir(path)
    store = store if store is not None else make_typestore()
    mcaps = sorted(bag.glob('*.mcap'))
    if len(mcaps) != 1:
        raise BagError(f'{bag}: expected one .mcap file, found {len(mcaps)}')
    src = mcaps[0]
    if (bag / 'metadata.yaml').is_file():
        try:
            with BagReader(bag, store) as r:
                return RecoveryReport(bag, 'intact', {t: n for t, (_, n) in r.info.topics.items()},
                                      scan_mcap(src).chunks, 0)
        except BagError:
            pass
    scan = scan_mcap(src)
    work = bag.parent / f'.{bag.name}.recovering'
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    closed = work / 'closed.mcap'  # the complete records, a data-end record and a footer
    with open(src, 'rb') as fi, open(closed, 'wb') as fo:
        remaining = scan.complete_end
        while remaining > 0:
            buf = fi.read(min(remaining, 1 << 22))
            if not buf:
                break
            fo.write(buf)
            remaining -= len(buf)
        if not scan.has_footer:
            fo.write(bytes([OP_DATA_END]) + struct.pack('<QI', 4, 0))
            fo.write(bytes([OP_FOOTER]) + struct.pack('<QQQI', 20, 0, 0, 0))
        fo.write(MCAP_MAGIC)
    reader = McapReader(closed)
    try:
        reader.open()
        out = BagWriter(work / bag.name, store, chunk_size=DEFAULT_CHUNK_SIZE)
        by_id = {}
        for c in reader.connections:
            kind = qos_kind_of(c.topic, getattr(c.ext, 'offered_qos_profiles', ()))
            out.add_topic(c.topic, c.msgtype, kind)
            by_id[c.id] = c.topic
        for c, t_ns, raw in reader.messages(reader.connections):
            out.write(by_id[c.id], t_ns, bytes(raw))
        out.close()
    except (ReaderError, OSError, ValueError) as e:
        raise BagError(f'{bag}: cannot recover: {e}') from e
    finally:
        reader.close()
    # swap: <bag>/ <- recovered bag; the original files go to <bag>/unfinished/
    keep = work / bag.name / 'unfinished'
    keep.mkdir()
    for f in bag.iterdir():
        shutil.move(str(f), str(keep / f.name))
    for f in (work / bag.name).iterdir():
        shutil.move(str(f), str(bag / f.name))
    shutil.rmtree(work, ignore_errors=True)
    return RecoveryReport(bag, 'recovered', dict(out.counts), scan.chunks,
                          scan.size - scan.complete_end)
