#!/bin/sh
# Spontaneous-style speech from espeak-ng 1.51 into $OUT/espeak/: hesitations, fillers, restarts
# and pauses of 0.2-1.2 s, at rates of 100-210 wpm and pitches 5-70, with creaky (+croak), klatt,
# male and female voices. espeak-ng writes 22.05 kHz; sox resamples to 16 kHz mono 16-bit without
# dither (-D), so the files are the same bits on every run.
set -e
OUT=${OUT:-/tmp/gemaps_fidelity}
mkdir -p "$OUT/espeak"
mk() { # name voice rate pitch text
  espeak-ng -m -v "$2" -s "$3" -p "$4" -w "$OUT/espeak/$1.22k.wav" "$5"
  sox -D "$OUT/espeak/$1.22k.wav" -r 16000 -c 1 -b 16 "$OUT/espeak/$1.wav"
  rm "$OUT/espeak/$1.22k.wav"
}
T1='Well, <break time="600ms"/> uh, <break time="400ms"/> I was thinking, you know, that we could, um <break time="800ms"/> maybe go there tomorrow? <break time="300ms"/> Or not. <break time="1s"/> I mean, it depends, <break time="250ms"/> right, on the, the weather and, uh, <break time="700ms"/> whatever else comes up. <break time="500ms"/> So yeah.'
T2='So the thing is, <break time="300ms"/> hmm, <break time="900ms"/> it kind of, it kind of works, but <break time="200ms"/> not always. <break time="600ms"/> Like, last week, <break time="400ms"/> we tried it twice and, uh, <break time="1200ms"/> nothing. <break time="350ms"/> Nothing at all! <break time="500ms"/> And then, er, suddenly it did.'
T3='Okay, okay. <break time="500ms"/> Let me, let me just, uh, <break time="700ms"/> find the, where is it, <break time="400ms"/> the file. <break time="1s"/> Right, here. <break time="300ms"/> No wait, <break time="600ms"/> that is the old one. Hmm. <break time="800ms"/> Sorry, um, one second.'
T4='I dunno, <break time="400ms"/> honestly, <break time="250ms"/> I think people, people just, you know, <break time="700ms"/> they want something simple. <break time="500ms"/> Uh huh. <break time="300ms"/> Yeah, <break time="900ms"/> simple, and, and cheap, <break time="400ms"/> and that is, that is kind of it, really.'
mk sp1_m3_slow_low   en-us+m3     120 15 "$T1"
mk sp2_croak_low     en+croak     140  5 "$T2"
mk sp3_f2_fast_high  en-us+f2     210 70 "$T3"
mk sp4_m1_mid        en-gb+m1     165 35 "$T4"
mk sp5_f4_slow       en-us+f4     115 50 "$T2"
mk sp6_m7_fast_low   en+m7        200 10 "$T1"
mk sp7_croak_mid     en-us+croak  170 30 "$T3"
mk sp8_f1_mid        en-gb+f1     150 60 "$T4"
mk sp9_m2_vslow      en+m2        100 25 "$T3"
mk sp10_klatt_mid    en-us+klatt  180 40 "$T2"
