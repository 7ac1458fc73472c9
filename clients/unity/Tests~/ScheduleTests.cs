// Tests of the engine-free client code outside Unity (mono's mcs + mono; run by the service's
// `cargo test`, see tests/unity_client.rs). The folder ends in "~" so Unity never imports it.
//
// JsonUtility exists only inside Unity, so JsonUtilityEmulator below reproduces the semantics the
// data classes rely on: public instance fields (inherited ones included) matched by exact name;
// a field missing from the JSON keeps its default — a new instance for a [Serializable] class,
// an empty array, "" for a string, 0 / false for numbers; unknown JSON keys are ignored;
// dictionaries are not supported.
//
// Usage: mono ScheduleTests.exe SCHEDULE_V2.json
using System;
using System.Collections;
using System.Collections.Generic;
using System.Globalization;
using System.IO;
using System.Reflection;
using System.Text;
using ExpressGesture;

static class ScheduleTests
{
    static int failures;

    static int Main(string[] args)
    {
        if (args.Length != 1)
        {
            Console.Error.WriteLine("usage: ScheduleTests.exe SCHEDULE_V2.json");
            return 2;
        }
        string text = File.ReadAllText(args[0], Encoding.UTF8);
        foreach (Action test in new Action[] {
            () => GoldenSchedule(text), LabelsAndKnownParameters, UnknownFieldsAreIgnored, WavRoundTrip })
        {
            try
            {
                test();
            }
            catch (Exception e)
            {
                Check(false, test.Method.Name + " threw " + e);
            }
        }
        if (failures > 0)
        {
            Console.Error.WriteLine(failures + " check(s) failed");
            return 1;
        }
        Console.WriteLine("ok: schedule and WAV encoder checks passed");
        return 0;
    }

    static void Check(bool condition, string what)
    {
        if (!condition)
        {
            failures++;
            Console.Error.WriteLine("FAILED: " + what);
        }
    }

    static void GoldenSchedule(string text)
    {
        var s = JsonUtilityEmulator.FromJson<Schedule>(text);
        var raw = (Dictionary<string, object>)MiniJson.Parse(text);
        var rawGestures = (List<object>)raw["gestures"];

        Check(s.schema == Schedule.Schema2, "schema is " + Schedule.Schema2 + ", got " + s.schema);
        Check(s.fps == 30f, "fps 30");
        Check(Math.Abs(s.audio.duration_s - 9.6550625) < 1e-12, "audio.duration_s");
        Check(s.audio.sample_rate_hz == 22050, "audio.sample_rate_hz");
        Check(string.Join(",", s.database.parameters) == "velocity,acceleration,size,swivel,hand_opening",
            "database.parameters, got " + string.Join(",", s.database.parameters));
        Check(s.database.license.StartsWith("MIT OR Apache-2.0"), "database.license");
        Check(s.model.kind == "prior", "model.kind");
        Check(s.settings.match_mode == "rank" && !s.settings.no_repeat, "settings");
        Check(s.settings.speaker == "" && s.settings.seed == 0 && !s.settings.ScaleIsSet(),
            "absent optional settings read as defaults");
        Check(s.gestures.Length == rawGestures.Count && s.gestures.Length == 5,
            "5 gestures, got " + s.gestures.Length);
        // The first slot (0.18 s) leaves no time for an unhurried preparation from rest.
        Check(s.warnings != null && s.warnings.Length == 1 && s.warnings[0].code == "slot_dropped",
            "one slot_dropped warning");

        for (int i = 0; i < s.gestures.Length; i++)
        {
            var g = s.gestures[i];
            var rg = (Dictionary<string, object>)rawGestures[i];
            Check(g.index == i, "gesture " + i + ": index");
            Check(g.preparation.present && g.stroke.present, "gesture " + i + ": preparation and stroke present");
            bool hasRetraction = rg.ContainsKey("retraction");
            Check(g.retraction.present == hasRetraction,
                "gesture " + i + ": retraction.present == " + hasRetraction);
            if (!hasRetraction)
            {
                Check(g.retraction.start_s == 0 && g.retraction.end_s == 0,
                    "gesture " + i + ": an absent phase is JsonUtility's default instance");
            }
            Check(g.stroke.start_s < g.stroke.end_s && g.preparation.end_s == g.stroke.start_s,
                "gesture " + i + ": phase times");
            var m = (Dictionary<string, object>)rg["match"];
            var normalized = (Dictionary<string, object>)m["normalized"];
            // Every parameter: the JSON's value when given, JsonUtility's 0 when left out.
            foreach (var pair in new[] {
                new { name = "normalized", values = g.match.normalized, json = (Dictionary<string, object>)m["normalized"] },
                new { name = "raw", values = g.match.raw, json = (Dictionary<string, object>)m["raw"] },
                new { name = "predicted", values = g.predicted, json = (Dictionary<string, object>)rg["predicted"] } })
            {
                foreach (string p in ParameterValues.Names)
                {
                    double got = (double)typeof(ParameterValues).GetField(p).GetValue(pair.values);
                    object given;
                    double expected = pair.json.TryGetValue(p, out given) ? (double)(MiniJson.Number)given : 0;
                    Check(got == expected, "gesture " + i + ": " + pair.name + "." + p + " " + got + " vs " + expected);
                }
            }
            Check(Array.IndexOf(new[] { "beat", "palm_up", "shaping", "sweep", "deictic", "cyclic" },
                    g.match.label) >= 0, "gesture " + i + ": a procedural label, got " + g.match.label);
            Check(g.match.hand == "right" || g.match.hand == "left" || g.match.hand == "both",
                "gesture " + i + ": match.hand");
            double v;
            Check(g.predicted.TryGet(s, "velocity", out v) && v == g.predicted.velocity,
                "gesture " + i + ": predicted velocity is known");
            Check(g.predicted.TryGet(s, "hand_opening", out v) && v == g.predicted.hand_opening,
                "gesture " + i + ": hand_opening is known to this database");
        }
        Check(!s.gestures[1].retraction.present, "gesture 1 has no retraction");
        Check(s.gestures[2].preparation.from == "previous", "gesture 2 comes from the previous stroke");
        Check(s.gestures[0].preparation.from == "rest", "gesture 0 comes from rest");
        Check(s.gestures[4].retraction.present, "the last gesture retracts");
    }

    static void LabelsAndKnownParameters()
    {
        const string json = "{\"schema\":\"expressgesture.schedule/2\",\"fps\":60.0,"
            + "\"database\":{\"id\":\"x\",\"gestures\":2,\"parameters\":[\"velocity\",\"hand_opening\"],\"license\":\"l\"},"
            + "\"settings\":{\"match_mode\":\"distance\",\"peak_prominence\":0.5,\"peak_min_distance_s\":1.1,"
            + "\"no_repeat\":true,\"speaker\":\"anna\",\"seed\":18446744073709551615,"
            + "\"scale\":{\"velocity\":2.0,\"acceleration\":1.0,\"size\":1.0,\"swivel\":1.0,\"hand_opening\":0.5}},"
            + "\"gestures\":[{\"index\":0,\"pitch_peak_s\":1.0,\"window\":{\"start_s\":0.0,\"end_s\":2.0},"
            + "\"stroke\":{\"present\":true,\"start_s\":0.8,\"end_s\":1.2},"
            + "\"predicted\":{\"velocity\":0.25,\"hand_opening\":0.75},"
            + "\"match\":{\"gesture_id\":1,\"source\":\"procedural\",\"speaker\":\"p\",\"label\":\"palm_up\",\"hand\":\"both\","
            + "\"normalized\":{\"velocity\":0.3,\"hand_opening\":0.7},\"raw\":{\"velocity\":0.6,\"hand_opening\":1.1},"
            + "\"score\":3.5,\"candidates_considered\":2}}],\"warnings\":[{\"code\":\"slot_dropped\",\"message\":\"m\"}]}";
        var s = JsonUtilityEmulator.FromJson<Schedule>(json);
        var g = s.gestures[0];
        Check(g.match.label == "palm_up", "match.label");
        Check(!g.preparation.present && !g.retraction.present && g.stroke.present,
            "only the stroke is present");
        double v;
        Check(g.predicted.TryGet(s, "hand_opening", out v) && v == 0.75, "hand_opening known here");
        Check(!g.predicted.TryGet(s, "swivel", out v), "swivel unknown here");
        Check(s.settings.seed == ulong.MaxValue && s.settings.speaker == "anna", "seed and speaker");
        Check(s.settings.ScaleIsSet() && s.settings.scale.velocity == 2.0, "settings.scale");
        Check(s.warnings.Length == 1 && s.warnings[0].code == "slot_dropped", "warnings");
        Check(Math.Abs(s.FrameTime(30) - 0.5f) < 1e-6, "frame 30 at 60 fps is 0.5 s");
    }

    static void UnknownFieldsAreIgnored()
    {
        var s = JsonUtilityEmulator.FromJson<Schedule>(
            "{\"schema\":\"expressgesture.schedule/2\",\"future\":{\"a\":[1,2]},\"fps\":25,\"gestures\":[]}");
        Check(s.fps == 25f && s.gestures.Length == 0 && s.database.parameters.Length == 0,
            "unknown fields are ignored, missing ones default");
        var e = JsonUtilityEmulator.FromJson<ErrorResponse>(
            "{\"error\":{\"code\":\"audio_too_short\",\"message\":\"at least 0.1 s\",\"request_id\":\"r1\"}}");
        Check(e.error.code == "audio_too_short" && e.error.request_id == "r1", "error body");
    }

    static void WavRoundTrip()
    {
        const int rate = 44100, channels = 2, frames = 4410;
        var samples = new float[frames * channels];
        for (int i = 0; i < frames; i++)
        {
            samples[2 * i] = (float)(0.8 * Math.Sin(2 * Math.PI * 440 * i / rate));
            samples[2 * i + 1] = (float)(0.3 * Math.Cos(2 * Math.PI * 220 * i / rate));
        }
        samples[0] = 1.5f;            // clipped to full scale
        samples[1] = -1f;
        samples[2] = float.NaN;       // silence, not noise
        samples[3] = -7f;
        byte[] wav = WavEncoder.Encode(samples, channels, rate);

        // An independent reader: RIFF header, fmt chunk, data chunk.
        Check(Encoding.ASCII.GetString(wav, 0, 4) == "RIFF" && Encoding.ASCII.GetString(wav, 8, 4) == "WAVE",
            "RIFF/WAVE header");
        Check(BitConverter.ToUInt32(wav, 4) == wav.Length - 8, "RIFF size");
        Check(Encoding.ASCII.GetString(wav, 12, 4) == "fmt " && BitConverter.ToUInt32(wav, 16) == 16, "fmt chunk");
        Check(BitConverter.ToUInt16(wav, 20) == 1, "PCM");
        Check(BitConverter.ToUInt16(wav, 22) == channels, "channels");
        Check(BitConverter.ToUInt32(wav, 24) == rate, "sample rate");
        Check(BitConverter.ToUInt32(wav, 28) == rate * channels * 2, "byte rate");
        Check(BitConverter.ToUInt16(wav, 32) == channels * 2 && BitConverter.ToUInt16(wav, 34) == 16,
            "block align and bits");
        Check(Encoding.ASCII.GetString(wav, 36, 4) == "data" && BitConverter.ToUInt32(wav, 40) == samples.Length * 2,
            "data chunk");
        Check(wav.Length == 44 + samples.Length * 2, "file length");
        double worst = 0;
        for (int i = 0; i < samples.Length; i++)
        {
            short pcm = BitConverter.ToInt16(wav, 44 + 2 * i);
            float expected = float.IsNaN(samples[i]) ? 0f : Math.Max(-1f, Math.Min(1f, samples[i]));
            worst = Math.Max(worst, Math.Abs(pcm / 32767.0 - expected));
        }
        Check(worst <= 0.5 / 32767 + 1e-9, "samples within half a step, worst " + worst);
        Check(BitConverter.ToInt16(wav, 44) == 32767 && BitConverter.ToInt16(wav, 46) == -32767
            && BitConverter.ToInt16(wav, 48) == 0 && BitConverter.ToInt16(wav, 50) == -32767,
            "clipping and NaN");
        bool refused = false;
        try { WavEncoder.Encode(new float[3], 2, rate); } catch (ArgumentException) { refused = true; }
        Check(refused, "a partial frame is refused");
    }
}

/// A small JSON reader: objects → Dictionary<string, object>, arrays → List<object>, numbers →
/// double (their text kept in MiniJson.Number for integer targets), strings, bools, null.
static class MiniJson
{
    public sealed class Number
    {
        public readonly string Text;
        public Number(string text) { Text = text; }
        public static explicit operator double(Number n)
        {
            return double.Parse(n.Text, NumberStyles.Float, CultureInfo.InvariantCulture);
        }
    }

    public static object Parse(string text)
    {
        int at = 0;
        object value = Value(text, ref at);
        Space(text, ref at);
        if (at != text.Length) throw new FormatException("trailing characters at " + at);
        return value;
    }

    static void Space(string s, ref int at)
    {
        while (at < s.Length && char.IsWhiteSpace(s[at])) at++;
    }

    static object Value(string s, ref int at)
    {
        Space(s, ref at);
        if (at >= s.Length) throw new FormatException("unexpected end");
        char c = s[at];
        if (c == '{')
        {
            var obj = new Dictionary<string, object>();
            at++;
            Space(s, ref at);
            if (s[at] == '}') { at++; return obj; }
            while (true)
            {
                Space(s, ref at);
                string key = String(s, ref at);
                Space(s, ref at);
                Expect(s, ref at, ':');
                obj[key] = Value(s, ref at);
                Space(s, ref at);
                if (s[at] == ',') { at++; continue; }
                Expect(s, ref at, '}');
                return obj;
            }
        }
        if (c == '[')
        {
            var list = new List<object>();
            at++;
            Space(s, ref at);
            if (s[at] == ']') { at++; return list; }
            while (true)
            {
                list.Add(Value(s, ref at));
                Space(s, ref at);
                if (s[at] == ',') { at++; continue; }
                Expect(s, ref at, ']');
                return list;
            }
        }
        if (c == '"') return String(s, ref at);
        if (s.Substring(at).StartsWith("true")) { at += 4; return true; }
        if (s.Substring(at).StartsWith("false")) { at += 5; return false; }
        if (s.Substring(at).StartsWith("null")) { at += 4; return null; }
        int start = at;
        while (at < s.Length && "+-0123456789.eE".IndexOf(s[at]) >= 0) at++;
        if (start == at) throw new FormatException("unexpected '" + c + "' at " + at);
        return new Number(s.Substring(start, at - start));
    }

    static void Expect(string s, ref int at, char c)
    {
        if (at >= s.Length || s[at] != c) throw new FormatException("expected '" + c + "' at " + at);
        at++;
    }

    static string String(string s, ref int at)
    {
        Expect(s, ref at, '"');
        var sb = new StringBuilder();
        while (s[at] != '"')
        {
            if (s[at] == '\\')
            {
                at++;
                char e = s[at++];
                switch (e)
                {
                    case 'n': sb.Append('\n'); break;
                    case 't': sb.Append('\t'); break;
                    case 'r': sb.Append('\r'); break;
                    case 'b': sb.Append('\b'); break;
                    case 'f': sb.Append('\f'); break;
                    case 'u': sb.Append((char)Convert.ToInt32(s.Substring(at, 4), 16)); at += 4; break;
                    default: sb.Append(e); break;
                }
            }
            else
            {
                sb.Append(s[at++]);
            }
        }
        at++;
        return sb.ToString();
    }
}

/// JsonUtility.FromJson's semantics for the types the client uses (see the file's head).
static class JsonUtilityEmulator
{
    public static T FromJson<T>(string json) where T : new()
    {
        var parsed = MiniJson.Parse(json) as Dictionary<string, object>;
        if (parsed == null) throw new ArgumentException("JsonUtility reads objects only");
        return (T)Fill(typeof(T), parsed);
    }

    static object Fill(Type type, Dictionary<string, object> json)
    {
        object target = Activator.CreateInstance(type);
        foreach (FieldInfo field in type.GetFields(BindingFlags.Public | BindingFlags.Instance))
        {
            if (field.IsInitOnly || field.IsLiteral) continue;
            object value;
            field.SetValue(target, json != null && json.TryGetValue(field.Name, out value) && value != null
                ? Convert(field.FieldType, value, field.Name)
                : Default(field.FieldType));
        }
        return target;
    }

    static object Default(Type type)
    {
        if (type == typeof(string)) return "";
        if (type.IsArray) return Array.CreateInstance(type.GetElementType(), 0);
        if (typeof(IDictionary).IsAssignableFrom(type))
            throw new NotSupportedException("JsonUtility does not serialise dictionaries");
        if (type.IsClass && type.IsDefined(typeof(SerializableAttribute), false)) return Fill(type, null);
        return type.IsValueType ? Activator.CreateInstance(type) : null;
    }

    static object Convert(Type type, object value, string name)
    {
        var number = value as MiniJson.Number;
        if (type == typeof(string)) return value as string ?? "";
        if (type == typeof(bool)) return value is bool && (bool)value;
        if (number != null)
        {
            var inv = CultureInfo.InvariantCulture;
            if (type == typeof(double)) return (double)number;
            if (type == typeof(float)) return (float)(double)number;
            if (type == typeof(int)) return int.Parse(number.Text, inv);
            if (type == typeof(long)) return long.Parse(number.Text, inv);
            if (type == typeof(ulong)) return ulong.Parse(number.Text, inv);
            if (type == typeof(uint)) return uint.Parse(number.Text, inv);
        }
        if (type.IsArray)
        {
            var list = value as List<object> ?? new List<object>();
            Array array = Array.CreateInstance(type.GetElementType(), list.Count);
            for (int i = 0; i < list.Count; i++)
                array.SetValue(Convert(type.GetElementType(), list[i], name + "[" + i + "]"), i);
            return array;
        }
        if (typeof(IDictionary).IsAssignableFrom(type))
            throw new NotSupportedException("JsonUtility does not serialise dictionaries (" + name + ")");
        var obj = value as Dictionary<string, object>;
        if (type.IsClass && obj != null) return Fill(type, obj);
        // A JSON value of the wrong kind: JsonUtility leaves the default.
        return Default(type);
    }
}
