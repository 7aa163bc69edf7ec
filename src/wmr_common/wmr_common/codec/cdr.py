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


class _Template:
    """The CDR bytes of a message whose strings and sequence lengths never change, with the offsets
    of its stamps and numbers: each message is a copy of the template with those written in. This
    is what a node publishes on a per-step topic: rclpy's conversion of a typed message walks
    every nested field in Python (an Odometry's two 36-element covariance arrays included) and
    cost a third of the trajectory generator's wall time."""

    def __init__(self):
        self.buf = bytearray(_CDR_LE)
        self.numbers: dict[int, tuple[str, int]] = {}  # offset -> struct codes, their count

    def _align(self, size: int) -> int:
        self.buf += bytes((-(len(self.buf) - 4)) % size)
        return len(self.buf)

    def stamp(self) -> int:
        """A builtin_interfaces/Time or Duration; its offset."""
        offset = self._align(4)
        self.buf += bytes(8)
        self.numbers[offset] = ('iI', 2)
        return offset

    def uint32(self, value: int) -> None:
        self._align(4)
        self.buf += _U32.pack(value)

    def string(self, text: str) -> None:
        data = text.encode('utf-8')
        self.uint32(len(data) + 1)
        self.buf += data + b'\x00'

    def strings(self, texts: Sequence[str]) -> None:
        self.uint32(len(texts))
        for text in texts:
            self.string(text)

    def doubles(self, n: int) -> tuple[int, struct.Struct]:
        """``n`` float64, zero in the template; their offset and the Struct that writes them."""
        offset = self._align(8) if n else len(self.buf)
        self.buf += bytes(8 * n)
        if n:
            self.numbers[offset] = (f'{n}d', n)
        return offset, struct.Struct(f'<{n}d')

    def reader(self, *offsets: int) -> '_Layout':
        """Reads the numbers at ``offsets`` (those of :meth:`stamp` and :meth:`doubles`) from a
        message laid out as this template."""
        return _Layout(bytes(self.buf), self.numbers, offsets)

    def sequence(self, n: int) -> tuple[int, struct.Struct]:
        """A sequence of ``n`` float64 (its count, then the numbers)."""
        self.uint32(n)
        return self.doubles(n)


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
