// Samples (floats in −1…1, interleaved channels, as AudioClip.GetData returns them) → a 16-bit PCM
// RIFF/WAVE file the service decodes. Engine-free (System only), so it is tested outside Unity.
using System;

namespace ExpressGesture
{
    public static class WavEncoder
    {
        /// A WAV file of `samples` (interleaved, `channels` per frame) at `sampleRate` Hz.
        /// Values beyond ±1 are clipped; NaN becomes 0.
        public static byte[] Encode(float[] samples, int channels, int sampleRate)
        {
            if (samples == null) throw new ArgumentNullException("samples");
            if (channels < 1 || channels > 65535) throw new ArgumentOutOfRangeException("channels");
            if (sampleRate < 1) throw new ArgumentOutOfRangeException("sampleRate");
            if (samples.Length % channels != 0)
                throw new ArgumentException("samples must hold whole frames of " + channels + " channels");
            long dataBytes = 2L * samples.Length;
            if (dataBytes > uint.MaxValue - 36)
                throw new ArgumentException("too many samples for one WAV file");

            var wav = new byte[44 + dataBytes];
            int blockAlign = 2 * channels;
            WriteAscii(wav, 0, "RIFF");
            WriteU32(wav, 4, (uint)(36 + dataBytes));
            WriteAscii(wav, 8, "WAVE");
            WriteAscii(wav, 12, "fmt ");
            WriteU32(wav, 16, 16);
            WriteU16(wav, 20, 1); // PCM
            WriteU16(wav, 22, (ushort)channels);
            WriteU32(wav, 24, (uint)sampleRate);
            WriteU32(wav, 28, (uint)(sampleRate * blockAlign));
            WriteU16(wav, 32, (ushort)blockAlign);
            WriteU16(wav, 34, 16);
            WriteAscii(wav, 36, "data");
            WriteU32(wav, 40, (uint)dataBytes);
            for (int i = 0; i < samples.Length; i++)
            {
                WriteU16(wav, 44 + 2 * i, (ushort)ToPcm16(samples[i]));
            }
            return wav;
        }

        /// One sample to 16 bits: clipped to ±1, scaled by 32767, rounded to nearest.
        public static short ToPcm16(float sample)
        {
            if (float.IsNaN(sample)) return 0;
            float clipped = Math.Max(-1f, Math.Min(1f, sample));
            return (short)Math.Round(clipped * 32767f, MidpointRounding.AwayFromZero);
        }

        static void WriteAscii(byte[] b, int at, string s)
        {
            for (int i = 0; i < s.Length; i++) b[at + i] = (byte)s[i];
        }

        static void WriteU16(byte[] b, int at, ushort v)
        {
            b[at] = (byte)v;
            b[at + 1] = (byte)(v >> 8);
        }

        static void WriteU32(byte[] b, int at, uint v)
        {
            b[at] = (byte)v;
            b[at + 1] = (byte)(v >> 8);
            b[at + 2] = (byte)(v >> 16);
            b[at + 3] = (byte)(v >> 24);
        }
    }
}
