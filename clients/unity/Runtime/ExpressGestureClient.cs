// Talks to an ExpressGesture server from Unity: AudioClip → WAV → POST /v1/gestures, answered with
// the Schedule (format=json) or the animation as glTF binary (format=glb).
using System;
using System.Text;
using System.Threading.Tasks;
using UnityEngine;
using UnityEngine.Networking;

namespace ExpressGesture
{
    public class ExpressGestureClient : MonoBehaviour
    {
        [Tooltip("Base URL of the service, e.g. http://127.0.0.1:8080 (no trailing /v1).")]
        public string serverUrl = "http://127.0.0.1:8080";

        [Tooltip("The server's EXPRESSGESTURE_API_KEY, sent as a bearer token; empty when auth is off.")]
        public string apiKey = "";

        [Tooltip("Extra query parameters, e.g. \"fps=30&no_repeat=true\" (names as in the API).")]
        public string tuning = "";

        [Tooltip("Seconds before a request is abandoned (the server's own deadline is 60 s).")]
        public int timeoutSeconds = 90;

        /// The Schedule for `clip`: gesture timing, phases, predictions and matches.
        public async Task<Schedule> RequestSchedule(AudioClip clip)
        {
            byte[] body = await Post(Encode(clip), "json", "application/json");
            var schedule = JsonUtility.FromJson<Schedule>(Encoding.UTF8.GetString(body));
            if (schedule == null || schedule.schema != Schedule.Schema2)
            {
                throw new ExpressGestureException("unsupported_schema",
                    "expected a Schedule of schema " + Schedule.Schema2 + ", got "
                    + (schedule == null ? "nothing" : schedule.schema));
            }
            return schedule;
        }

        /// The animation for `clip` as GLB bytes (load them with GesturePlayer). The Schedule is
        /// inside too, in the asset's `extras`.
        public Task<byte[]> RequestGlb(AudioClip clip)
        {
            return Post(Encode(clip), "glb", "model/gltf-binary");
        }

        /// The clip's samples as a 16-bit PCM WAV file (any rate and channel count: the server
        /// mixes to mono and resamples).
        public static byte[] Encode(AudioClip clip)
        {
            var samples = new float[clip.samples * clip.channels];
            if (!clip.GetData(samples, 0))
            {
                throw new ArgumentException("the AudioClip's samples cannot be read; set its Load Type "
                    + "to Decompress On Load (streamed and compressed clips cannot be read)");
            }
            return WavEncoder.Encode(samples, clip.channels, clip.frequency);
        }

        async Task<byte[]> Post(byte[] wav, string format, string accept)
        {
            string url = serverUrl.TrimEnd('/') + "/v1/gestures?format=" + format
                + (string.IsNullOrEmpty(tuning) ? "" : "&" + tuning.TrimStart('?', '&'));
            using (var request = new UnityWebRequest(url, UnityWebRequest.kHttpVerbPOST))
            {
                request.uploadHandler = new UploadHandlerRaw(wav) { contentType = "audio/wav" };
                request.downloadHandler = new DownloadHandlerBuffer();
                request.SetRequestHeader("Accept", accept);
                if (!string.IsNullOrEmpty(apiKey))
                {
                    request.SetRequestHeader("Authorization", "Bearer " + apiKey);
                }
                request.timeout = timeoutSeconds;
                var operation = request.SendWebRequest();
                while (!operation.isDone)
                {
                    await Task.Yield();
                }
                if (request.result == UnityWebRequest.Result.ConnectionError)
                {
                    throw new ExpressGestureException("connection_error",
                        request.error + " (is the server running at " + serverUrl + "?)");
                }
                byte[] data = request.downloadHandler.data ?? new byte[0];
                if (request.responseCode != 200)
                {
                    // Every error of the service is {"error": {"code", "message", "request_id"}}.
                    var error = JsonUtility.FromJson<ErrorResponse>(Encoding.UTF8.GetString(data));
                    if (error != null && error.error != null && !string.IsNullOrEmpty(error.error.code))
                    {
                        throw new ExpressGestureException(error.error.code, error.error.message,
                            (int)request.responseCode, error.error.request_id);
                    }
                    throw new ExpressGestureException("http_" + request.responseCode,
                        request.error ?? "HTTP " + request.responseCode, (int)request.responseCode);
                }
                return data;
            }
        }
    }

    /// Records from the default microphone into an AudioClip, trimmed to what was said.
    public class MicrophoneRecording
    {
        readonly AudioClip buffer;
        readonly string device;

        /// Starts recording (at most `maxSeconds`, 16 kHz: what the analysis runs at).
        public MicrophoneRecording(int maxSeconds = 60, string device = null)
        {
            this.device = device;
            buffer = Microphone.Start(device, false, maxSeconds, 16000);
        }

        /// Stops and returns the recorded part.
        public AudioClip Stop()
        {
            int recorded = Microphone.GetPosition(device);
            Microphone.End(device);
            if (recorded <= 0)
            {
                recorded = buffer.samples;
            }
            var samples = new float[recorded * buffer.channels];
            buffer.GetData(samples, 0);
            var clip = AudioClip.Create("speech", recorded, buffer.channels, buffer.frequency, false);
            clip.SetData(samples, 0);
            return clip;
        }
    }
}
