// The Schedule JSON of ExpressGesture, schema "expressgesture.schedule/2" (docs/architecture.md §5
// of the service), as classes that Unity's JsonUtility reads: public fields named exactly as the
// JSON keys, no properties, no dictionaries.
//
// How JsonUtility treats what the service leaves out, and how to read it:
//   - A phase that does not exist (a gesture without `preparation` or `retraction`) is omitted by
//     the service; JsonUtility still fills the field with a default instance, whose `present` is
//     false. Test `present`, never the times, to know whether a phase exists.
//   - An unknown parameter (the database does not measure it, e.g. `hand_opening` without
//     fingers) is omitted and reads as 0. `database.parameters` lists the known ones: use
//     `Schedule.Knows(name)` or `ParameterValues.TryGet`.
//   - `settings.speaker`, `settings.seed`, `settings.scale` and `match.label` are omitted when not
//     set; they read as "", 0 and all-zero factors (`ScaleIsSet()` tells).
// Engine-free: only System is used, so this file compiles outside Unity too (the service's CI
// builds it with mono's mcs and parses the golden Schedule with it).
using System;

namespace ExpressGesture
{
    [Serializable]
    public class Schedule
    {
        public const string Schema2 = "expressgesture.schedule/2";

        public string schema;
        public AudioInfo audio;
        public float fps;
        public DatabaseInfo database;
        public ModelInfo model;
        public Settings settings;
        public Gesture[] gestures;
        public Warning[] warnings;

        /// True when the database measures the parameter (`velocity`, …, `hand_opening`), so
        /// that the values under that name in `predicted`, `match.normalized` and `match.raw`
        /// are real numbers rather than JsonUtility's default 0.
        public bool Knows(string parameter)
        {
            return database != null && database.parameters != null
                && Array.IndexOf(database.parameters, parameter) >= 0;
        }

        /// The time of animation frame k on the audio's time base, s.
        public float FrameTime(int k)
        {
            return k / fps;
        }
    }

    [Serializable]
    public class AudioInfo
    {
        public double duration_s;
        public int sample_rate_hz;
        public int analysis_rate_hz;
    }

    [Serializable]
    public class DatabaseInfo
    {
        public string id;
        public int gestures;
        public string[] parameters;
        public string license;
    }

    [Serializable]
    public class ModelInfo
    {
        public string id;
        public string kind;
    }

    [Serializable]
    public class Settings
    {
        public string match_mode;
        public double peak_prominence;
        public double peak_min_distance_s;
        public bool no_repeat;
        public string speaker;
        public ulong seed;
        public ParameterValues scale;

        /// True when the request scaled any prediction (the service sends `scale` only then, and
        /// always with all five factors, which are never all 0 when sent unless asked for).
        public bool ScaleIsSet()
        {
            return scale != null && (scale.velocity != 0 || scale.acceleration != 0
                || scale.size != 0 || scale.swivel != 0 || scale.hand_opening != 0);
        }
    }

    [Serializable]
    public class Gesture
    {
        public int index;
        public double pitch_peak_s;
        public Interval window;
        public Preparation preparation;
        public Phase stroke;
        public Phase retraction;
        public ParameterValues predicted;
        public Match match;
    }

    [Serializable]
    public class Interval
    {
        public double start_s;
        public double end_s;
    }

    /// A gesture phase; `present` is false when the service omitted it.
    [Serializable]
    public class Phase
    {
        public bool present;
        public double start_s;
        public double end_s;

        public double Duration()
        {
            return end_s - start_s;
        }
    }

    /// The movement into a stroke; `from` is "rest" or "previous" (then the previous gesture
    /// has no retraction).
    [Serializable]
    public class Preparation : Phase
    {
        public string from;
    }

    [Serializable]
    public class Match
    {
        public int gesture_id;
        public string source;
        public string speaker;
        /// The stroke's label (e.g. "beat", "palm_up"); "" when the stroke has none.
        public string label;
        /// "left", "right" or "both".
        public string hand;
        public ParameterValues normalized;
        public ParameterValues raw;
        public double score;
        public int candidates_considered;
    }

    /// The five expressive parameters. Only those in `database.parameters` are real values.
    [Serializable]
    public class ParameterValues
    {
        public static readonly string[] Names =
            { "velocity", "acceleration", "size", "swivel", "hand_opening" };

        public double velocity;
        public double acceleration;
        public double size;
        public double swivel;
        public double hand_opening;

        /// The value of `parameter` when the schedule's database knows it.
        public bool TryGet(Schedule schedule, string parameter, out double value)
        {
            value = 0;
            if (!schedule.Knows(parameter))
            {
                return false;
            }
            switch (parameter)
            {
                case "velocity": value = velocity; return true;
                case "acceleration": value = acceleration; return true;
                case "size": value = size; return true;
                case "swivel": value = swivel; return true;
                case "hand_opening": value = hand_opening; return true;
                default: return false;
            }
        }
    }

    [Serializable]
    public class Warning
    {
        public string code;
        public string message;
    }
}

namespace ExpressGesture
{
    /// The body of every error answer: {"error": {"code", "message", "request_id"}}.
    [Serializable]
    public class ErrorResponse
    {
        public ErrorBody error;
    }

    [Serializable]
    public class ErrorBody
    {
        public string code;
        public string message;
        public string request_id;
    }

    /// A request the service refused (code and message as it sent them) or could not reach.
    public class ExpressGestureException : Exception
    {
        public readonly string Code;
        public readonly int Status;
        public readonly string RequestId;

        public ExpressGestureException(string code, string message, int status = 0, string requestId = "")
            : base(code + ": " + message)
        {
            Code = code;
            Status = status;
            RequestId = requestId;
        }
    }
}
