"""openSMILE's intermediate data levels, frame by frame, for finding where a descriptor departs.

Usage: raw_reference.py WAV OUT.csv [--levels L1;L2;...]
Default levels: gemapsv01b_logPitch;gemapsv01b_formants;gemapsv01b_lpc (F0, the raw formants
and bandwidths before voicing and smoothing, the LPC coefficients). Other useful ones:
gemapsv01b_outpR (the 11 kHz resampled frame of the formant branch) and gemapsv01b_fftcH25 (the
20 ms complex spectrum, in openSMILE's packing: re0, re_nyquist, re1, im1, ...; im with the
opposite sign to numpy's). Level names are those of the eGeMAPSv02 config of the opensmile
package. Works on a temporary copy of that config whose LLD sink reads the given levels.
Run with the reference venv: /opt/ref-venv/bin/python raw_reference.py ...
"""
import argparse, os, shutil, tempfile

import opensmile

LLD_LINE = "reader.dmLevel = egemapsv02_lldsetE_smo;egemapsv02_lldsetF_smo"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("wav")
    ap.add_argument("out")
    ap.add_argument("--levels", default="gemapsv01b_logPitch;gemapsv01b_formants;gemapsv01b_lpc")
    a = ap.parse_args()
    src = os.path.join(os.path.dirname(opensmile.__file__), "core", "config")
    with tempfile.TemporaryDirectory() as tmp:
        cfg = os.path.join(tmp, "config")
        shutil.copytree(src, cfg)
        conf = os.path.join(cfg, "egemaps", "v02", "eGeMAPSv02.conf")
        text = open(conf).read()
        if LLD_LINE not in text:
            raise SystemExit(f"{conf}: the LLD sink line changed; update LLD_LINE")
        open(conf, "w").write(text.replace(LLD_LINE, f"reader.dmLevel = {a.levels}"))
        smile = opensmile.Smile(feature_set=conf,
                                feature_level=opensmile.FeatureLevel.LowLevelDescriptors)
        df = smile.process_file(a.wav)
    df.reset_index(drop=True).to_csv(a.out, float_format="%.9g", index_label="frame")


if __name__ == "__main__":
    main()
