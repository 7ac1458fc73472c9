// Loads an ExpressGesture GLB at run time with glTFast and plays it, in step with the speech, on
// a Humanoid character.
//
// The GLB's skeleton is the service's standard rig (Mixamo joint names without the "mixamorig:"
// prefix, T-pose bind, Y up, facing +Z). glTFast instantiates it with a legacy Animation; this
// component builds a Humanoid Avatar for that skeleton (the names map one to one onto Unity's
// human bones, below) and copies the muscle pose onto the target character every frame through
// HumanPoseHandler, which is Unity's own retargeting: any correctly configured Humanoid works,
// whatever its proportions and bone names.
using System;
using System.Collections.Generic;
using System.Threading.Tasks;
using GLTFast;
using UnityEngine;

namespace ExpressGesture
{
    public class GesturePlayer : MonoBehaviour
    {
        [Tooltip("The character to animate: its Animator needs a valid Humanoid Avatar "
            + "(model import settings → Rig → Animation Type: Humanoid).")]
        public Animator target;

        [Tooltip("Plays the speech; the animation follows its clock.")]
        public AudioSource voice;

        [Tooltip("Show the GLB's own grey mannequin (useful without a character).")]
        public bool showMannequin = false;

        GameObject source;
        Animation clipPlayer;
        AnimationState state;
        HumanPoseHandler sourcePose;
        HumanPoseHandler targetPose;
        HumanPose pose;

        /// Unity human bone name for every standard-rig joint that has one.
        static readonly Dictionary<string, string> HumanBones = BuildHumanBoneMap();

        /// Replaces the current motion with the one in `glb`.
        public async Task Load(byte[] glb)
        {
            Unload();
            var import = new GltfImport();
            var settings = new ImportSettings { AnimationMethod = AnimationMethod.Legacy };
            if (!await import.LoadGltfBinary(glb, null, settings))
            {
                throw new ExpressGestureException("invalid_glb", "glTFast could not read the GLB");
            }
            source = new GameObject("ExpressGesture motion");
            source.transform.SetParent(transform, false);
            if (!await import.InstantiateMainSceneAsync(source.transform))
            {
                throw new ExpressGestureException("invalid_glb", "glTFast could not instantiate the GLB");
            }
            foreach (var renderer in source.GetComponentsInChildren<Renderer>())
            {
                renderer.enabled = showMannequin;
            }
            clipPlayer = source.GetComponentInChildren<Animation>();
            if (clipPlayer == null || clipPlayer.clip == null)
            {
                throw new ExpressGestureException("invalid_glb", "the GLB has no animation");
            }
            state = clipPlayer[clipPlayer.clip.name];
            state.wrapMode = WrapMode.ClampForever;

            // The avatar is built while the skeleton still stands in its bind pose (the T-pose
            // Unity's Humanoid wants), before the first frame is sampled.
            Transform root = clipPlayer.transform;
            Avatar avatar = AvatarBuilder.BuildHumanAvatar(root.gameObject, Describe(root));
            if (!avatar.isValid || !avatar.isHuman)
            {
                throw new ExpressGestureException("invalid_rig",
                    "the GLB's skeleton does not map to a Humanoid avatar (expected the standard rig's joint names)");
            }
            sourcePose = new HumanPoseHandler(avatar, root);
            if (target != null)
            {
                targetPose = new HumanPoseHandler(target.avatar, target.transform);
            }
        }

        /// Starts the speech and the motion together.
        public void Play(AudioClip speech)
        {
            if (state == null) throw new InvalidOperationException("Load a GLB first");
            if (voice != null)
            {
                voice.clip = speech;
                voice.Play();
            }
            clipPlayer.Play(state.name);
        }

        void LateUpdate()
        {
            if (state == null) return;
            // The audio is the clock: frame k of the animation belongs to audio time k / fps.
            if (voice != null && voice.isPlaying)
            {
                state.time = voice.time;
            }
            if (sourcePose != null && targetPose != null)
            {
                sourcePose.GetHumanPose(ref pose);
                targetPose.SetHumanPose(ref pose);
            }
        }

        void OnDestroy()
        {
            Unload();
        }

        void Unload()
        {
            sourcePose?.Dispose();
            targetPose?.Dispose();
            sourcePose = targetPose = null;
            state = null;
            if (source != null) Destroy(source);
        }

        /// The human bone mapping and the bind pose of every transform below `root`.
        static HumanDescription Describe(Transform root)
        {
            var human = new List<HumanBone>();
            var skeleton = new List<SkeletonBone>();
            foreach (var t in root.GetComponentsInChildren<Transform>())
            {
                skeleton.Add(new SkeletonBone
                {
                    name = t.name,
                    position = t.localPosition,
                    rotation = t.localRotation,
                    scale = t.localScale,
                });
                string humanName;
                if (HumanBones.TryGetValue(t.name, out humanName))
                {
                    var bone = new HumanBone { boneName = t.name, humanName = humanName };
                    bone.limit.useDefaultValues = true;
                    human.Add(bone);
                }
            }
            return new HumanDescription
            {
                human = human.ToArray(),
                skeleton = skeleton.ToArray(),
                upperArmTwist = 0.5f,
                lowerArmTwist = 0.5f,
                upperLegTwist = 0.5f,
                lowerLegTwist = 0.5f,
                armStretch = 0.05f,
                legStretch = 0.05f,
                feetSpacing = 0f,
                hasTranslationDoF = false,
            };
        }

        static Dictionary<string, string> BuildHumanBoneMap()
        {
            var map = new Dictionary<string, string>
            {
                { "Hips", "Hips" }, { "Spine", "Spine" }, { "Spine1", "Chest" },
                { "Spine2", "UpperChest" }, { "Neck", "Neck" }, { "Head", "Head" },
            };
            foreach (var side in new[] { "Left", "Right" })
            {
                map[side + "Shoulder"] = side + "Shoulder";
                map[side + "Arm"] = side + "UpperArm";
                map[side + "ForeArm"] = side + "LowerArm";
                map[side + "Hand"] = side + "Hand";
                map[side + "UpLeg"] = side + "UpperLeg";
                map[side + "Leg"] = side + "LowerLeg";
                map[side + "Foot"] = side + "Foot";
                map[side + "ToeBase"] = side + "Toes";
                var fingers = new[] { "Thumb", "Index", "Middle", "Ring", "Pinky" };
                var human = new[] { "Thumb", "Index", "Middle", "Ring", "Little" };
                var segments = new[] { "Proximal", "Intermediate", "Distal" };
                for (int f = 0; f < fingers.Length; f++)
                {
                    for (int s = 0; s < 3; s++)
                    {
                        map[side + "Hand" + fingers[f] + (s + 1)] = side + " " + human[f] + " " + segments[s];
                    }
                }
            }
            return map;
        }
    }
}
