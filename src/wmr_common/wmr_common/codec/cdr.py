"""The CDR primitives: XCDR1 as rmw_fastrtps writes it, a reader, and the byte templates of the
messages a node writes as bytes."""
from __future__ import annotations

import operator
import struct
from typing import Mapping, Sequence


NS = 1_000_000_000
HARDWARE_ID = 'wmr'  # the hardware_id of every diagnostic status the graph writes


class CodecError(ValueError):
    """A message does not carry what its topic's contract says (``reason`` names the defect)."""

    def __init__(self, reason: str, detail: str):
        self.reason = reason
        self.detail = detail
        super().__init__(f'{reason}: {detail}')


# XCDR1 as rmw_fastrtps writes it: a 4-byte encapsulation header (0x00 0x01: little endian; 0x00 0x00:
# big), then the fields, each aligned to its size counted from the end of that header; a string is
# a uint32 length that counts a final NUL, the bytes, the NUL; a sequence a uint32 count, the items.
_CDR_LE = b'\x00\x01\x00\x00'


class _CdrReader:
    def __init__(self, data: bytes, what: str):
        if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
            raise CodecError('cdr', f'not a CDR {what} ({len(data)} bytes)')
        self.data, self.pos, self.what = data, 4, what
        little = data[1] == 1
        self.u32 = (_U32 if little else _U32_BE).unpack_from
        self.i32 = (_I32 if little else _I32_BE).unpack_from
        self.little = little

    def _at(self, size: int) -> int:
        pos = self.pos + (-(self.pos - 4)) % size
        if pos + size > len(self.data):
            raise CodecError('cdr', f'truncated CDR {self.what}')
        self.pos = pos + size
        return pos

    def uint32(self) -> int:
        return self.u32(self.data, self._at(4))[0]

    def int32(self) -> int:
        return self.i32(self.data, self._at(4))[0]

    def byte(self) -> int:
        return self.data[self._at(1)]

    def doubles(self, n: int) -> tuple[float, ...]:
        """``n`` consecutive float64 (an array, or fields that follow each other)."""
        if n == 0:
            return ()
        pos = self._at(8)
        self.pos = pos + 8 * n
        if self.pos > len(self.data):
            raise CodecError('cdr', f'truncated CDR {self.what}')
        return struct.unpack_from(('<' if self.little else '>') + 'd' * n, self.data, pos)

    def skip_string(self) -> None:
        n = self.uint32()
        self.pos += n

    def string(self) -> str:
        n = self.uint32()
        if n < 1 or self.pos + n > len(self.data):
            raise CodecError('cdr', f'bad string in CDR {self.what}')
        start, self.pos = self.pos, self.pos + n
        return self.data[start:start + n - 1].decode('utf-8', errors='replace')


_NULS = (b'\x00', b'\x00' * 2, b'\x00' * 3, b'\x00' * 4)  # a string's NUL and padding
_STRINGS: dict[str, bytes] = {}  # texts written often (keys, modes, flags) -> their CDR
_STRINGS_KEPT = 4096


def _cdr_string(text: str) -> bytes:
    """A CDR string at a 4-aligned offset: its length (counting the NUL), the bytes, the NUL and
    the padding that aligns the next field to 4."""
    data = _STRINGS.get(text)
    if data is None:
        encoded = text.encode('utf-8')
        n = len(encoded) + 1
        data = _U32.pack(n) + encoded + _NULS[(-n) % 4]
        if len(_STRINGS) < _STRINGS_KEPT:
            _STRINGS[text] = data
    return data


_U32, _I32 = struct.Struct('<I'), struct.Struct('<i')
_U32_BE, _I32_BE = struct.Struct('>I'), struct.Struct('>i')
_STAMP = struct.Struct('<iI')
_ONE = _U32.pack(1)


class _Marks:
    """Numbers that mark the fields of a prototype message: each mark's bytes differ from every
    other mark's and from the bytes a message's strings, counts and zeros give, so that each one is
    found once in the prototype's CDR (:class:`_Template` checks it)."""

    def __init__(self):
        self.count = 0

    def stamp(self) -> tuple[int, int]:
        """(sec, nanosec) for a builtin_interfaces/Time or Duration."""
        self.count += 1
        return 0x4D52_0000 + self.count, 999_000_000 + self.count

    def doubles(self, n: int) -> tuple[float, ...]:
        """``n`` float64 for fields that follow each other (an array, a sequence, a vector)."""
        first, self.count = self.count, self.count + n
        return tuple(1e300 * (1 + i / 4096) for i in range(first + 1, first + n + 1))


class _Template:
    """The CDR bytes of a message whose strings and sequence lengths never change, with the offsets
    of its stamps and numbers: each message is a copy of the template with those written in. This
    is what a node publishes on a per-step topic: rclpy's conversion of a typed message walks
    every nested field in Python (an Odometry's two 36-element covariance arrays included) and
    cost a third of the trajectory generator's wall time.

    The bytes are rclpy's own: ``prototype`` is a typed message with its strings and sequences as
    every message will have them and its stamps and numbers set to :class:`_Marks`; rclpy
    serialises it, and :meth:`stamp` and :meth:`doubles` locate each mark's bytes, note the offset
    and write zeros there. No alignment is computed here. A message's template is built at its
    first use (``functools.cache``): rclpy and the message packages cost a process that writes
    and reads none of these messages (the bring-up, for one) 0.7 s of CPU to import."""

    def __init__(self, prototype):
        from rclpy.serialization import serialize_message
        self.buf = bytearray(serialize_message(prototype))
        if self.buf[:4] != _CDR_LE:  # the offsets and Structs below are little endian
            raise RuntimeError(f'{type(prototype).__name__} not serialised as little-endian CDR')
        self.numbers: dict[int, tuple[str, int]] = {}  # offset -> struct codes, their count
        self.what = type(prototype).__name__

    def _locate(self, data: bytes, code: str, count: int) -> int:
        offset = self.buf.find(data)
        if offset < 0 or self.buf.find(data, offset + 1) >= 0:
            raise RuntimeError(f'a mark of {self.what} found {"twice" if offset >= 0 else "nowhere"}'
                               ' in its CDR')
        self.buf[offset:offset + len(data)] = bytes(len(data))
        self.numbers[offset] = (code, count)
        return offset

    def stamp(self, mark: tuple[int, int]) -> int:
        """The offset of a builtin_interfaces/Time or Duration set to ``mark``."""
        return self._locate(_STAMP.pack(*mark), 'iI', 2)

    def doubles(self, marks: Sequence[float]) -> tuple[int, struct.Struct]:
        """The offset of the ``len(marks)`` float64 set to ``marks``, one after the other, and the
        Struct that writes them."""
        n = len(marks)
        pack = struct.Struct(f'<{n}d')
        if n == 0:  # an empty sequence: nothing to write
            return len(self.buf), pack
        return self._locate(pack.pack(*marks), f'{n}d', n), pack

    def reader(self, *offsets: int) -> '_Layout':
        """Reads the numbers at ``offsets`` (those of :meth:`stamp` and :meth:`doubles`) from a
        message laid out as this template."""
        return _Layout(bytes(self.buf), self.numbers, offsets)


class _Layout:
    """The numbers of a message laid out exactly as a template -- the messages the graph's own
    nodes publish -- read in one unpack: the bytes between the numbers (the encapsulation, the
    strings, the sequence counts, the padding) must equal the template's. Any other layout (a
    longer frame_id, big-endian CDR, a third joint) reads as None, for the general reader."""

    def __init__(self, template: bytes, numbers: Mapping[int, tuple[str, int]],
                 wanted: Sequence[int]):
        codes, consts, picked, pos, index = ['<'], [], [], 0, 0
        for offset in sorted(numbers):
            code, count = numbers[offset]
            if offset > pos:
                codes.append(f'{offset - pos}s')
                consts.append(index)
                index += 1
            codes.append(code)
            if offset in wanted:
                picked.append((wanted.index(offset), range(index, index + count)))
            index += count
            pos = offset + struct.calcsize('<' + code)
        if len(template) > pos:
            codes.append(f'{len(template) - pos}s')
            consts.append(index)
        assert len(consts) >= 2 and len(picked) == len(wanted)  # itemgetter returns tuples
        self.size = len(template)
        self.unpack = struct.Struct(''.join(codes)).unpack
        self.consts = operator.itemgetter(*consts)
        self.const_values = self.consts(self.unpack(template))
        self.picked = operator.itemgetter(*[i for _, indices in sorted(picked) for i in indices])

    def __call__(self, data: bytes) -> tuple | None:
        if len(data) != self.size:
            return None
        values = self.unpack(data)
        if self.consts(values) != self.const_values:
            return None
        return self.picked(values)


def _put_stamp(buf: bytearray, offset: int, ns: int) -> None:
    sec, nanosec = divmod(ns, NS)
    _STAMP.pack_into(buf, offset, sec, nanosec)
