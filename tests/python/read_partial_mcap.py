"""Reads a keepsight recording with the `mcap` package (Foxglove's own Python reader), as a
user would, and prints what it holds as one JSON line: messages per topic, the last log time,
and whether the file ends with a footer. Exits 1 with the reader's error if the file cannot
be read to its end: a partial recording must still read up to its last complete chunk.

Usage: python read_partial_mcap.py FILE.mcap
"""

import json
import sys

from mcap.reader import NonSeekingReader, make_reader


def main(path: str) -> int:
    counts = {}
    last_log_time = 0
    try:
        # Linear read with every chunk's CRC checked (and the data-section CRC, when set).
        with open(path, "rb") as f:
            for _schema, channel, message in NonSeekingReader(
                f, validate_crcs=True
            ).iter_messages(log_time_order=False):
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
                last_log_time = max(last_log_time, message.log_time)
        # The seeking reader (what `mcap` tools use on a file): footer, then summary or scan.
        with open(path, "rb") as f:
            reader = make_reader(f, validate_crcs=True)
            seeking = sum(1 for _ in reader.iter_messages(log_time_order=False))
            has_summary = reader.get_summary() is not None
    except Exception as e:  # the reader's own error, whatever its class
        print(f"{path}: {type(e).__name__}: {e}", file=sys.stderr)
        return 1
    print(
        json.dumps(
            {
                "counts": counts,
                "messages": sum(counts.values()),
                "seeking_messages": seeking,
                "last_log_time": last_log_time,
                "has_summary": has_summary,
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
