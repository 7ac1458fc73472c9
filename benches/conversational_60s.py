#!/usr/bin/env python3
"""One minute of conversational-style speech for benchmarks: HiFiTTS speaker 6097's utterances
(CC BY 4.0, ../shared/data/speech_hifitts_6097) in file-name order, each followed by a pause of
0.2-0.9 s as between the phrases of a conversation (a fixed pseudo-random sequence, so the file is
the same every time), cut at 60.0 s. 16 kHz mono 16-bit, standard library only.

Usage: python3 benches/conversational_60s.py [SHARED_DIR] OUT.wav
"""
import random
import sys
import wave
from pathlib import Path

RATE = 16000
SECONDS = 60.0


def main() -> None:
    shared = Path(sys.argv[1] if len(sys.argv) > 2 else "../shared")
    out = Path(sys.argv[-1])
    clips = sorted((shared / "data/speech_hifitts_6097/audio").glob("*.wav"))
    pauses = random.Random(6097)
    frames = bytearray()
    wanted = int(SECONDS * RATE) * 2
    for clip in clips:
        with wave.open(str(clip)) as w:
            assert (w.getframerate(), w.getnchannels(), w.getsampwidth()) == (RATE, 1, 2), clip
            frames += w.readframes(w.getnframes())
        frames += bytes(2 * int(pauses.uniform(0.2, 0.9) * RATE))
        if len(frames) >= wanted:
            break
    with wave.open(str(out), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(RATE)
        w.writeframes(bytes(frames[:wanted]))


if __name__ == "__main__":
    main()
