openapi: 3.1.0
info:
  title: ExpressGesture
  version: 0.1.0
  summary: Co-speech gesture animation from speech audio by database matching.
  description: |
    Speech audio in, a gesture schedule (JSON) or animation (BVH) out, after Ferstl, Neff &
    McDonnell, "ExpressGesture" (CAVW 2021). This document is the contract the service
    implements and is served as written at `GET /openapi.yaml`.

    Every response carries `X-Request-Id` (the client's, echoed, or a generated UUID). Responses
    are compressed (gzip, br) when the client accepts it. Audio is processed in memory and never
    stored.

    Errors, for every status, are `{"error": {"code", "message", "request_id"}}` with a stable
    snake_case `code`.

    Generation runs on a bounded worker pool. A request is admitted before its body is read; when
    every worker and queue place is taken the answer is an immediate 503 `overloaded` with
    `Retry-After: 1`. The deadline (60 s by default) counts from arrival, queueing included.

    When the service runs with an API key, every path needs `Authorization: Bearer <key>` except
    `/healthz`, `/readyz`, `/metrics`, `/openapi.yaml` and the page (`/` and `/web/…`, which asks
    for the token itself), which stay open (so an unknown path answers 401 before 404). On every route an unknown or repeated query parameter is a 400.
  license:
    name: see the repository
servers:
  - url: http://127.0.0.1:8080
security:
  - {}
  - bearerAuth: []
paths:
  /v1/gestures:
    post:
      operationId: generateGestures
      summary: Generate gestures for a speech clip
      description: |
        The body is an audio file, raw or as multipart field `audio`: WAV (PCM 8/16/24/32-bit or
        32-bit float), FLAC, MP3 or Ogg Vorbis, any channel count, any sample rate from 8 to
        384 kHz. The format is recognised from the bytes (magic numbers), not from the
        `Content-Type`: any accepted raw type only says that the body is the file itself, and a
        type that disagrees with the content (an Ogg file sent as `audio/mpeg`) is decoded as what
        it is. A recognised but unsupported format (Ogg Opus, AAC, WebM …), a corrupt stream or one
        cut short of the length its header declares is a 415 `unsupported_audio` naming what was
        found (e.g. "Ogg Opus is not supported", "MP3 stream truncated at 4.8 s of the 9.7 s its
        header declares"). The query's `format` wins over
        `Accept` (`application/json`, `application/x-bvh`, `model/gltf-binary`); the default is JSON.
        Silence or noise without pitch peaks is a 200 with zero gestures and a `no_pitch_peaks`
        warning (for BVH and GLB: a full-length idle animation, the warnings in
        `X-ExpressGesture-Warnings`).
      parameters:
        - $ref: '#/components/parameters/PeakProminence'
        - $ref: '#/components/parameters/PeakMinDistance'
        - $ref: '#/components/parameters/MatchMode'
        - $ref: '#/components/parameters/Speaker'
        - $ref: '#/components/parameters/Labels'
        - $ref: '#/components/parameters/ScaleVelocity'
        - $ref: '#/components/parameters/ScaleAcceleration'
        - $ref: '#/components/parameters/ScaleSize'
        - $ref: '#/components/parameters/ScaleSwivel'
        - $ref: '#/components/parameters/ScaleHandOpening'
        - $ref: '#/components/parameters/NoRepeat'
        - $ref: '#/components/parameters/Fps'
        - $ref: '#/components/parameters/Seed'
        - $ref: '#/components/parameters/Rig'
        - $ref: '#/components/parameters/GestureFormat'
        - $ref: '#/components/parameters/RequestId'
      requestBody:
        required: true
        description: The audio file (at most the body limit, 64 MiB by default).
        content:
          audio/wav:
            schema: {type: string, format: binary}
          audio/x-wav:
            schema: {type: string, format: binary}
          audio/wave:
            schema: {type: string, format: binary}
          audio/vnd.wave:
            schema: {type: string, format: binary}
          audio/flac:
            schema: {type: string, format: binary}
          audio/x-flac:
            schema: {type: string, format: binary}
          audio/mpeg:
            schema: {type: string, format: binary}
          audio/mp3:
            schema: {type: string, format: binary}
          audio/ogg:
            schema: {type: string, format: binary}
          audio/vorbis:
            schema: {type: string, format: binary}
          application/ogg:
            schema: {type: string, format: binary}
          application/octet-stream:
            schema: {type: string, format: binary}
          multipart/form-data:
            schema:
              type: object
              required: [audio]
              properties:
                audio:
                  type: string
                  format: binary
                  description: The audio file (WAV, FLAC, MP3 or Ogg Vorbis).
      responses:
        '200':
          description: The schedule (JSON) or the animation (BVH or glTF binary).
          headers:
            X-Request-Id: {$ref: '#/components/headers/RequestId'}
            X-ExpressGesture-Warnings: {$ref: '#/components/headers/Warnings'}
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Schedule'}
            application/x-bvh:
              schema: {type: string, description: BVH text covering the whole audio.}
            model/gltf-binary:
              schema:
                type: string
                format: binary
                description: |
                  glTF 2.0 binary covering the whole audio, in metres, Y up: the skeleton as
                  nodes (joint names kept, rest rotations identity), a skin with inverse bind
                  matrices, a skinned mannequin mesh, one animation (a rotation channel per
                  joint, a translation channel for the root, one key per frame at k / fps), and
                  the Schedule JSON in `asset.extras`.
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '404': {$ref: '#/components/responses/UnknownRig'}
        '406': {$ref: '#/components/responses/NotAcceptable'}
        '413': {$ref: '#/components/responses/TooLarge'}
        '415': {$ref: '#/components/responses/UnsupportedMediaType'}
        '422': {$ref: '#/components/responses/Unprocessable'}
        '500': {$ref: '#/components/responses/Internal'}
        '503': {$ref: '#/components/responses/Unavailable'}
        '504': {$ref: '#/components/responses/DeadlineExceeded'}
  /v1/rigs:
    post:
      operationId: storeRig
      summary: Store a character's skeleton for `rig=ID`
      description: |
        The body is a character file: BVH, glTF 2.0 binary (GLB) or glTF JSON (its buffers are
        not needed), recognised from the bytes; `Content-Type` is not consulted. Its humanoid
        joints are found from names and structure (Mixamo, Unity Humanoid, Rigify, Bandai, CMU
        conventions). For glTF the skeleton is the first skin's joints in their bind pose (the
        nodes' rest transforms). The answer's `id` is the SHA-256 of the bytes (with joint names
        given, see below); uploading the same file again answers the same id. The service keeps at most `--max-rigs` characters (64 by
        default), in memory: beyond that the least recently stored is evicted, and `rig=ID` then
        answers 404 `unknown_rig` (upload it again). Files are limited to `--max-rig-mib` (16 MiB
        by default).

        Joints that names and structure do not find are named by the query parameters
        (`?left_wrist=Gripper_A&right_wrist=Gripper_B`; the other roles then follow from the
        structure; surrounding spaces are ignored). With any of them given, `id` is the SHA-256 of
        the bytes' 32-byte SHA-256 digest followed by one line `\nkey=name` per named role, in the
        order listed, so the same file named differently is another character. An empty value,
        one with control characters or an unknown parameter is a 400 `invalid_parameter`; a name
        the skeleton lacks a 422 `not_humanoid` naming it.
      parameters:
        - $ref: '#/components/parameters/RequestId'
        - {name: hips, in: query, required: false, schema: {type: string, minLength: 1}, description: 'The hips (pelvis) joint.'}
        - {name: left_clavicle, in: query, required: false, schema: {type: string, minLength: 1}, description: 'The left clavicle joint.'}
        - {name: left_shoulder, in: query, required: false, schema: {type: string, minLength: 1}, description: 'The left upper-arm joint.'}
        - {name: left_elbow, in: query, required: false, schema: {type: string, minLength: 1}, description: 'The left elbow (forearm) joint.'}
        - {name: left_wrist, in: query, required: false, schema: {type: string, minLength: 1}, description: 'The left wrist (hand) joint.'}
        - {name: right_clavicle, in: query, required: false, schema: {type: string, minLength: 1}, description: 'The right clavicle joint.'}
        - {name: right_shoulder, in: query, required: false, schema: {type: string, minLength: 1}, description: 'The right upper-arm joint.'}
        - {name: right_elbow, in: query, required: false, schema: {type: string, minLength: 1}, description: 'The right elbow (forearm) joint.'}
        - {name: right_wrist, in: query, required: false, schema: {type: string, minLength: 1}, description: 'The right wrist (hand) joint.'}
      requestBody:
        required: true
        description: The character file (BVH, GLB or glTF JSON).
        content:
          application/octet-stream:
            schema: {type: string, format: binary}
          model/gltf-binary:
            schema: {type: string, format: binary}
          model/gltf+json:
            schema: {type: string, format: binary}
          application/x-bvh:
            schema: {type: string, format: binary}
      responses:
        '201':
          description: Stored.
          headers:
            X-Request-Id: {$ref: '#/components/headers/RequestId'}
          content:
            application/json:
              schema: {$ref: '#/components/schemas/StoredRig'}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '406': {$ref: '#/components/responses/NotAcceptable'}
        '413': {$ref: '#/components/responses/TooLarge'}
        '422': {$ref: '#/components/responses/NotHumanoid'}
        '500': {$ref: '#/components/responses/Internal'}
        '503': {$ref: '#/components/responses/Unavailable'}
        '504': {$ref: '#/components/responses/DeadlineExceeded'}
  /v1/database:
    get:
      operationId: getDatabase
      summary: The serving gesture database (what `db inspect --json` prints)
      parameters:
        - $ref: '#/components/parameters/RequestId'
      responses:
        '200':
          description: Counts, skeleton, fps, parameter statistics, sources and licences.
          headers:
            X-Request-Id: {$ref: '#/components/headers/RequestId'}
          content:
            application/json:
              schema: {type: object, additionalProperties: true}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '406': {$ref: '#/components/responses/NotAcceptable'}
        '500': {$ref: '#/components/responses/Internal'}
        '503': {$ref: '#/components/responses/Unavailable'}
        '504': {$ref: '#/components/responses/DeadlineExceeded'}
  /v1/database/gestures/{id}:
    get:
      operationId: getGesture
      summary: One stroke of the database, as its entry or its motion
      parameters:
        - name: id
          in: path
          required: true
          description: The stroke's row in the database (0-based).
          schema: {type: integer, minimum: 0, maximum: 4294967295}
        - $ref: '#/components/parameters/Format'
        - $ref: '#/components/parameters/RequestId'
      responses:
        '200':
          description: The stroke's entry (as in `db inspect --gestures`) or its motion as BVH.
          headers:
            X-Request-Id: {$ref: '#/components/headers/RequestId'}
          content:
            application/json:
              schema: {$ref: '#/components/schemas/GestureEntry'}
            application/x-bvh:
              schema: {type: string}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '404': {$ref: '#/components/responses/NotFound'}
        '406': {$ref: '#/components/responses/NotAcceptable'}
        '500': {$ref: '#/components/responses/Internal'}
        '503': {$ref: '#/components/responses/Unavailable'}
        '504': {$ref: '#/components/responses/DeadlineExceeded'}
  /v1/model:
    get:
      operationId: getModel
      summary: The speech→parameter model's metadata
      parameters:
        - $ref: '#/components/parameters/RequestId'
      responses:
        '200':
          description: Kind, feature set, what it was trained on, cross-validation scores.
          headers:
            X-Request-Id: {$ref: '#/components/headers/RequestId'}
          content:
            application/json:
              schema:
                type: object
                required: [kind]
                properties:
                  kind: {type: string, enum: [prior, trained]}
                  feature_set: {type: string}
                additionalProperties: true
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '406': {$ref: '#/components/responses/NotAcceptable'}
        '500': {$ref: '#/components/responses/Internal'}
        '503': {$ref: '#/components/responses/Unavailable'}
        '504': {$ref: '#/components/responses/DeadlineExceeded'}
  /healthz:
    get:
      operationId: healthz
      summary: Liveness
      security: []
      parameters:
        - $ref: '#/components/parameters/RequestId'
      responses:
        '200':
          description: The process is up.
          headers:
            X-Request-Id: {$ref: '#/components/headers/RequestId'}
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Status'}
  /readyz:
    get:
      operationId: readyz
      summary: Readiness (database and model loaded, not shutting down)
      security: []
      parameters:
        - $ref: '#/components/parameters/RequestId'
      responses:
        '200':
          description: Ready to serve.
          headers:
            X-Request-Id: {$ref: '#/components/headers/RequestId'}
          content:
            application/json:
              schema: {$ref: '#/components/schemas/Status'}
        '503': {$ref: '#/components/responses/Unavailable'}
  /metrics:
    get:
      operationId: metrics
      summary: Prometheus metrics
      description: |
        `http_requests_total` and `http_request_duration_seconds` by method, route template and
        status; `expressgesture_queue_depth`, `expressgesture_busy_workers`,
        `expressgesture_workers`, `expressgesture_queue_capacity`.
      security: []
      parameters:
        - $ref: '#/components/parameters/RequestId'
      responses:
        '200':
          description: Prometheus text exposition format 0.0.4.
          headers:
            X-Request-Id: {$ref: '#/components/headers/RequestId'}
          content:
            text/plain:
              schema: {type: string}
  /openapi.yaml:
    get:
      operationId: openapi
      summary: This document
      security: []
      parameters:
        - $ref: '#/components/parameters/RequestId'
      responses:
        '200':
          description: The OpenAPI document the service implements.
          headers:
            X-Request-Id: {$ref: '#/components/headers/RequestId'}
          content:
            application/yaml:
              schema: {type: object, description: An OpenAPI 3.1 document.}
  /:
    get:
      operationId: page
      summary: The page for trying the service in a browser
      description: |
        Pick, drop or record a recording; the figure gestures in sync with the audio, over the
        Schedule as a timeline, with the tuning parameters as controls and downloads of the
        results. Served from the binary with its files under `/web/` (three.js vendored; nothing
        loads from elsewhere). Open without a token: the page sends the one typed into it.
      security: []
      parameters:
        - $ref: '#/components/parameters/RequestId'
      responses:
        '200':
          description: The page.
          headers:
            X-Request-Id: {$ref: '#/components/headers/RequestId'}
          content:
            text/html:
              schema: {type: string}
        '400': {$ref: '#/components/responses/BadRequest'}
  /web/{file}:
    get:
      operationId: pageFile
      summary: One of the page's files (its script, style sheet and the vendored three.js)
      security: []
      parameters:
        - name: file
          in: path
          required: true
          description: The file's path under /web/, slashes included (e.g. `vendor/three/build/three.module.js`).
          schema: {type: string}
        - $ref: '#/components/parameters/RequestId'
      responses:
        '200':
          description: The file.
          headers:
            X-Request-Id: {$ref: '#/components/headers/RequestId'}
          content:
            text/javascript:
              schema: {type: string}
            text/css:
              schema: {type: string}
            text/plain:
              schema: {type: string}
        '400': {$ref: '#/components/responses/BadRequest'}
        '404': {$ref: '#/components/responses/NotFound'}
components:
  securitySchemes:
    bearerAuth:
      type: http
      scheme: bearer
      description: Required on /v1 routes only when the service runs with an API key.
  parameters:
    PeakProminence:
      name: peak_prominence
      in: query
      description: Minimum pitch-peak prominence, Hz (default 0.5).
      schema: {type: number, minimum: 0, default: 0.5}
      example: 0.5
    PeakMinDistance:
      name: peak_min_distance_s
      in: query
      description: Peaks this close (s) to a taller one are dropped (default 1.1).
      schema: {type: number, minimum: 0.1, maximum: 10, default: 1.1}
      example: 1.1
    MatchMode:
      name: match_mode
      in: query
      description: Weighted ranks (default) or weighted distances of normalised values.
      schema: {type: string, enum: [rank, distance], default: rank}
      example: rank
    Speaker:
      name: speaker
      in: query
      description: Only strokes of this speaker (400 `unknown_speaker` if the database has none).
      schema: {type: string, minLength: 1}
    Labels:
      name: labels
      in: query
      description: >-
        Only strokes with one of these labels, comma-separated (e.g. `beat,palm_up`; the default
        database's are beat, palm_up, shaping, sweep, deictic, cyclic). 400 `unknown_label`
        naming the database's labels if one is not among them.
      schema: {type: string, minLength: 1}
      example: beat,palm_up
    ScaleVelocity:
      name: scale_velocity
      in: query
      description: Multiplier of the predicted velocity before search (default 1).
      schema: {type: number, minimum: 0, maximum: 10, default: 1}
      example: 1
    ScaleAcceleration:
      name: scale_acceleration
      in: query
      description: Multiplier of the predicted acceleration before search (default 1).
      schema: {type: number, minimum: 0, maximum: 10, default: 1}
      example: 1
    ScaleSize:
      name: scale_size
      in: query
      description: Multiplier of the predicted size before search (default 1).
      schema: {type: number, minimum: 0, maximum: 10, default: 1}
      example: 1
    ScaleSwivel:
      name: scale_swivel
      in: query
      description: Multiplier of the predicted swivel before search (default 1).
      schema: {type: number, minimum: 0, maximum: 10, default: 1}
      example: 1
    ScaleHandOpening:
      name: scale_hand_opening
      in: query
      description: Multiplier of the predicted hand opening before search (default 1).
      schema: {type: number, minimum: 0, maximum: 10, default: 1}
      example: 1
    NoRepeat:
      name: no_repeat
      in: query
      description: Never reuse a stroke within the request (default false).
      schema: {type: boolean, default: false}
      example: false
    Fps:
      name: fps
      in: query
      description: Frame rate of the animation (default the database's).
      schema: {type: number, minimum: 1, maximum: 240}
      example: 30
    Seed:
      name: seed
      in: query
      description: Seeded alternative takes; without it the deterministic best choice.
      schema: {type: integer, minimum: 0, maximum: 18446744073709551615}
      example: 42
    Rig:
      name: rig
      in: query
      description: |
        A stored character's id (`POST /v1/rigs`): the BVH answer is on that skeleton (its
        hierarchy, names, offsets and channel order) instead of the standard rig. BVH and JSON
        only (`format=glb` with `rig` is a 400); 404 `unknown_rig` when no character is stored
        under the id (never stored, or evicted).
      schema: {type: string, minLength: 1}
      example: sha256:0f2c…
    Format:
      name: format
      in: query
      description: Output format; wins over `Accept`.
      schema: {type: string, enum: [json, bvh], default: json}
      example: json
    GestureFormat:
      name: format
      in: query
      description: |
        Output format; wins over `Accept`: `json` the Schedule, `bvh` BVH text, `glb` glTF 2.0
        binary (with the Schedule in `asset.extras`).
      schema: {type: string, enum: [json, bvh, glb], default: json}
      example: json
    RequestId:
      name: X-Request-Id
      in: header
      description: |
        Echoed in the response's `X-Request-Id` when it is 1–128 printable ASCII characters
        without spaces; otherwise (or without it) a UUID is generated.
      schema: {type: string}
  headers:
    RequestId:
      description: The request's id (the client's, echoed, or a generated UUID).
      required: true
      schema: {type: string}
    Warnings:
      description: |
        BVH answers only, when there are warnings: `code: message` entries separated by `, `;
        inside an entry `%`, `,` and bytes outside printable ASCII are percent-encoded. At most
        the first 10 warnings, then `more: K further warnings (the JSON answer lists every one)`.
      schema: {type: string}
    RetryAfter:
      description: Seconds to wait before retrying.
      required: true
      schema: {type: string, enum: ['1']}
    WwwAuthenticate:
      description: The auth scheme.
      required: true
      schema: {type: string, enum: [Bearer]}
  responses:
    BadRequest:
      description: |
        `invalid_parameter` (a query or path value out of range, unknown or repeated; the message
        names it and its allowed range), `empty_body`, `invalid_multipart` (unreadable multipart
        or no `audio` field), `unknown_speaker`, `unknown_label`, `bad_request` (the body could not be read),
        `invalid_rig` (POST /v1/rigs: the body is no readable BVH, GLB or glTF skeleton).
      headers:
        X-Request-Id: {$ref: '#/components/headers/RequestId'}
      content:
        application/json:
          schema: {$ref: '#/components/schemas/Error'}
    Unauthorized:
      description: '`unauthorized`: missing or wrong bearer token (only when auth is on).'
      headers:
        X-Request-Id: {$ref: '#/components/headers/RequestId'}
        WWW-Authenticate: {$ref: '#/components/headers/WwwAuthenticate'}
      content:
        application/json:
          schema: {$ref: '#/components/schemas/Error'}
    NotFound:
      description: '`not_found`: no such gesture id (or route).'
      headers:
        X-Request-Id: {$ref: '#/components/headers/RequestId'}
      content:
        application/json:
          schema: {$ref: '#/components/schemas/Error'}
    UnknownRig:
      description: '`unknown_rig`: `rig` names no stored character (never stored, or evicted; upload it again).'
      headers:
        X-Request-Id: {$ref: '#/components/headers/RequestId'}
      content:
        application/json:
          schema: {$ref: '#/components/schemas/Error'}
    NotHumanoid:
      description: '`not_humanoid`: the skeleton was read but a humanoid role is missing (the message names it, e.g. the left wrist).'
      headers:
        X-Request-Id: {$ref: '#/components/headers/RequestId'}
      content:
        application/json:
          schema: {$ref: '#/components/schemas/Error'}
    NotAcceptable:
      description: '`not_acceptable`: `Accept` allows no format the route serves.'
      headers:
        X-Request-Id: {$ref: '#/components/headers/RequestId'}
      content:
        application/json:
          schema: {$ref: '#/components/schemas/Error'}
    TooLarge:
      description: '`body_too_large` (over the body limit, or for POST /v1/rigs the rig file limit) or `audio_too_long` (over the audio limit, 600 s by default).'
      headers:
        X-Request-Id: {$ref: '#/components/headers/RequestId'}
      content:
        application/json:
          schema: {$ref: '#/components/schemas/Error'}
    UnsupportedMediaType:
      description: |
        `unsupported_media_type` (a `Content-Type` that is none of the raw audio types of
        POST /v1/gestures, application/octet-stream or multipart/form-data) or `unsupported_audio`
        (not a WAV, FLAC, MP3 or Ogg Vorbis file, a format or encoding it cannot decode, a rate
        above 384 kHz, a corrupt stream, or one truncated; the message says what was found).
      headers:
        X-Request-Id: {$ref: '#/components/headers/RequestId'}
      content:
        application/json:
          schema: {$ref: '#/components/schemas/Error'}
    Unprocessable:
      description: |
        Audio that decodes but cannot be analysed: `audio_too_short` (< 0.1 s, or no samples),
        `invalid_samples` (NaN, infinite or beyond ±1000; full scale is ±1),
        `sample_rate_too_low` (< 8 kHz).
      headers:
        X-Request-Id: {$ref: '#/components/headers/RequestId'}
      content:
        application/json:
          schema: {$ref: '#/components/schemas/Error'}
    Internal:
      description: '`internal_error`: a failure inside the service, logged with the request id; no input should cause one.'
      headers:
        X-Request-Id: {$ref: '#/components/headers/RequestId'}
      content:
        application/json:
          schema: {$ref: '#/components/schemas/Error'}
    Unavailable:
      description: '`overloaded` (every worker and queue place taken) or `not_ready` (loading or shutting down).'
      headers:
        X-Request-Id: {$ref: '#/components/headers/RequestId'}
        Retry-After: {$ref: '#/components/headers/RetryAfter'}
      content:
        application/json:
          schema: {$ref: '#/components/schemas/Error'}
    DeadlineExceeded:
      description: '`deadline_exceeded`: not finished within the deadline, counted from arrival.'
      headers:
        X-Request-Id: {$ref: '#/components/headers/RequestId'}
      content:
        application/json:
          schema: {$ref: '#/components/schemas/Error'}
  schemas:
    Error:
      type: object
      required: [error]
      additionalProperties: false
      properties:
        error:
          type: object
          required: [code, message, request_id]
          additionalProperties: false
          properties:
            code:
              type: string
              enum:
                - invalid_parameter
                - empty_body
                - invalid_multipart
                - unknown_speaker
                - unknown_label
                - bad_request
                - invalid_rig
                - unauthorized
                - not_found
                - unknown_rig
                - method_not_allowed
                - not_acceptable
                - body_too_large
                - audio_too_long
                - unsupported_media_type
                - unsupported_audio
                - audio_too_short
                - invalid_samples
                - sample_rate_too_low
                - not_humanoid
                - internal_error
                - overloaded
                - not_ready
                - deadline_exceeded
            message: {type: string, description: What was wrong and how to fix it.}
            request_id: {type: string}
    StoredRig:
      type: object
      required: [id, format, joints, roles]
      properties:
        id: {type: string, description: '`sha256:` and the hex SHA-256 of the uploaded bytes, or with joint names given, of their digest and the names (see `POST /v1/rigs`).'}
        format: {type: string, enum: [bvh, glb, gltf]}
        joints: {type: integer, minimum: 1, description: Joints of the skeleton (end sites not counted).}
        roles:
          type: object
          description: |
            The joint found for each role: `hips`, `spine` and `neck` (lists, bottom first),
            `head`, per side `<side>_clavicle` (when there is one), `_shoulder`, `_elbow`,
            `_wrist`, and `_hip`, `_knee`, `_ankle`, `_toe` where legs are found.
          additionalProperties: true
    Status:
      type: object
      required: [status]
      properties:
        status: {type: string, enum: [ok, ready]}
    Interval:
      type: object
      required: [start_s, end_s]
      additionalProperties: false
      properties:
        start_s: {type: number}
        end_s: {type: number}
    ParameterValues:
      type: object
      description: The five expressive parameters; unknown ones are left out, never null.
      additionalProperties: false
      properties:
        velocity: {type: number}
        acceleration: {type: number}
        size: {type: number}
        swivel: {type: number}
        hand_opening: {type: number}
    Hand:
      type: string
      enum: [left, right, both]
    Schedule:
      type: object
      description: The Schedule JSON (`docs/architecture.md` §5), readable by Unity's JsonUtility.
      required: [schema, audio, fps, database, model, settings, gestures, warnings]
      additionalProperties: false
      properties:
        schema: {type: string, const: expressgesture.schedule/2}
        audio:
          type: object
          required: [duration_s, sample_rate_hz, analysis_rate_hz]
          additionalProperties: false
          properties:
            duration_s: {type: number, minimum: 0}
            sample_rate_hz: {type: integer, minimum: 8000, maximum: 384000}
            analysis_rate_hz: {type: integer}
        fps: {type: number, minimum: 1, maximum: 240}
        database:
          type: object
          required: [id, gestures, parameters, license]
          additionalProperties: false
          properties:
            id: {type: string}
            gestures: {type: integer, minimum: 0}
            parameters:
              type: array
              items: {type: string, enum: [velocity, acceleration, size, swivel, hand_opening]}
            license: {type: string}
        model:
          type: object
          required: [id, kind]
          additionalProperties: false
          properties:
            id: {type: string}
            kind: {type: string, enum: [prior, trained]}
        settings:
          type: object
          required: [match_mode, peak_prominence, peak_min_distance_s, no_repeat]
          additionalProperties: false
          properties:
            match_mode: {type: string, enum: [rank, distance]}
            peak_prominence: {type: number}
            peak_min_distance_s: {type: number}
            no_repeat: {type: boolean}
            speaker: {type: string}
            labels:
              type: array
              items: {type: string}
            seed: {type: integer, minimum: 0}
            scale: {$ref: '#/components/schemas/ParameterValues'}
        gestures:
          type: array
          items: {$ref: '#/components/schemas/ScheduledGesture'}
        warnings:
          type: array
          items:
            type: object
            required: [code, message]
            additionalProperties: false
            properties:
              code: {type: string}
              message: {type: string}
    ScheduledGesture:
      type: object
      required: [index, pitch_peak_s, window, preparation, stroke, predicted, match]
      additionalProperties: false
      properties:
        index: {type: integer, minimum: 0}
        pitch_peak_s: {type: number}
        window:
          description: The slot's feature window as analysed — twice the distance to the nearest other peak, its start then moved by at most 5 ms onto the 10 ms frame grid (docs/architecture.md §1).
          allOf: [{$ref: '#/components/schemas/Interval'}]
        preparation:
          type: object
          description: Like a Phase, with where it starts from.
          required: [present, start_s, end_s, from]
          additionalProperties: false
          properties:
            present: {type: boolean, const: true}
            start_s: {type: number}
            end_s: {type: number}
            from: {type: string, enum: [rest, previous]}
        stroke: {$ref: '#/components/schemas/Phase'}
        retraction: {$ref: '#/components/schemas/Phase'}
        predicted: {$ref: '#/components/schemas/ParameterValues'}
        match:
          type: object
          required: [gesture_id, source, speaker, hand, normalized, raw, score, candidates_considered]
          additionalProperties: false
          properties:
            gesture_id: {type: integer, minimum: 0}
            source: {type: string}
            speaker: {type: string}
            label: {type: string, description: "The stroke's label (generator kind or annotation label); omitted when it has none."}
            hand: {$ref: '#/components/schemas/Hand'}
            normalized: {$ref: '#/components/schemas/ParameterValues'}
            raw: {$ref: '#/components/schemas/ParameterValues'}
            score: {type: number}
            candidates_considered: {type: integer, minimum: 0}
    Phase:
      type: object
      description: A movement phase. `present` is always true; a phase that does not exist is left out, so a reader that fills absent objects with defaults (Unity's JsonUtility) sees present == false.
      required: [present, start_s, end_s]
      additionalProperties: false
      properties:
        present: {type: boolean, const: true}
        start_s: {type: number}
        end_s: {type: number}
    GestureEntry:
      type: object
      description: One stroke as `db inspect --gestures` lists it (`docs/architecture.md` §6).
      required: [id, source, start_frame, end_frame, hand, speaker, raw, normalized]
      properties:
        id: {type: integer, minimum: 0}
        source: {type: string}
        start_frame: {type: integer, minimum: 0}
        end_frame: {type: integer, minimum: 0}
        hand: {$ref: '#/components/schemas/Hand'}
        speaker: {type: string}
        label: {type: string}
        raw: {$ref: '#/components/schemas/ParameterValues'}
        normalized: {$ref: '#/components/schemas/ParameterValues'}
