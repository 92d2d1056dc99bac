// Drives a rigged sculptor GLB (docs/gltf.md) loaded by three.js's GLTFLoader from model
// parameters as `sculptor forward` reads them: shape, trait, expression (coefficients),
// global_rot, jaw_rot (axis-angle, rad), jaw_trans, transl (mm). The skinned result equals the
// model's forward pass (paper eq. (2)) when the components that are not morph targets keep the
// values the file was written with (they are baked into its bind mesh).
//
//   import * as THREE from 'three';
//   import { applySculptorParams } from './sculptor_rig.mjs';
//   applySculptorParams(THREE, gltf.scene, { jaw_rot: [0.2, 0, 0], shape: [1.5] });

const MM = 0.001;  // glTF is in metres, the model in millimetres

// The rig's pieces in a loaded scene: the skinned meshes (one per part, in the file's order),
// the bones root and jaw, and extras.sculptor of the mesh.
export function findSculptorRig(scene) {
  let info = null;
  const meshes = [];
  scene.traverse((o) => {
    if (o.userData && o.userData.sculptor && !info) info = o.userData.sculptor;
    if (o.isSkinnedMesh) meshes.push(o);
  });
  if (!info || meshes.length === 0) throw new Error('not a sculptor rig: no extras.sculptor or no skinned mesh');
  const bones = meshes[0].skeleton.bones;
  const root = bones.find((b) => b.name === 'root');
  const jaw = bones.find((b) => b.name === 'jaw');
  if (!root || !jaw) throw new Error('sculptor rig: bones root and jaw not found');
  return { info, meshes, root, jaw };
}

function quaternionFromAxisAngle(THREE, r) {
  const v = new THREE.Vector3(r[0], r[1], r[2]);
  const angle = v.length();
  const q = new THREE.Quaternion();
  if (angle > 0) q.setFromAxisAngle(v.divideScalar(angle), angle);
  return q;
}

// The morph weight of each target name for the parameters (Pose = R_jaw - I, row-major).
export function sculptorWeights(THREE, names, params) {
  const R = new THREE.Matrix4().makeRotationFromQuaternion(quaternionFromAxisAngle(THREE, params.jaw_rot ?? [0, 0, 0]));
  const e = R.elements;  // column-major: R[r][c] = e[4 c + r]
  const weights = {};
  for (const name of names) {
    let m;
    if ((m = /^Shape(\d+)/.exec(name))) weights[name] = (params.shape ?? [])[+m[1]] ?? 0;
    else if ((m = /^Trait(\d+)/.exec(name))) weights[name] = (params.trait ?? [])[+m[1]] ?? 0;
    else if ((m = /^Exp(\d+)/.exec(name))) weights[name] = (params.expression ?? [])[+m[1]] ?? 0;
    else if ((m = /^Pose(\d)(\d)$/.exec(name))) weights[name] = e[4 * +m[2] + +m[1]] - (m[1] === m[2] ? 1 : 0);
  }
  return weights;
}

// Sets the morph weights, the joints' rest positions (J(beta, gamma) moves with shape and
// trait: bindJoints + sum of (w - w_file) jointOffsets; the inverse bind matrices follow) and
// the bones' pose. Call scene.updateMatrixWorld(true) before reading vertices. moveJoints false
// leaves the joints where the file has them (a control for tests: wrong once the shape changes).
export function applySculptorParams(THREE, scene, params, { moveJoints = true } = {}) {
  const { info, meshes, root, jaw } = findSculptorRig(scene);
  const names = Object.keys(meshes[0].morphTargetDictionary ?? {});
  const weights = sculptorWeights(THREE, names, params);
  const fileWeights = sculptorWeights(THREE, names, info.params ?? {});
  for (const mesh of meshes)
    for (const name of names) mesh.morphTargetInfluences[mesh.morphTargetDictionary[name]] = weights[name];
  const J = info.bindJoints.map((p) => new THREE.Vector3(p[0], p[1], p[2]));
  for (const [name, offsets] of Object.entries(info.jointOffsets ?? {})) {
    const dw = (weights[name] ?? 0) - (fileWeights[name] ?? 0);
    if (dw === 0 || !moveJoints) continue;
    for (let j = 0; j < J.length; ++j) J[j].add(new THREE.Vector3(...offsets[j]).multiplyScalar(dw));
  }
  const transl = params.transl ?? [0, 0, 0], jawTrans = params.jaw_trans ?? [0, 0, 0];
  root.position.set(J[0].x + transl[0] * MM, J[0].y + transl[1] * MM, J[0].z + transl[2] * MM);
  root.quaternion.copy(quaternionFromAxisAngle(THREE, params.global_rot ?? [0, 0, 0]));
  jaw.position.set(J[1].x - J[0].x + jawTrans[0] * MM, J[1].y - J[0].y + jawTrans[1] * MM,
                   J[1].z - J[0].z + jawTrans[2] * MM);
  jaw.quaternion.copy(quaternionFromAxisAngle(THREE, params.jaw_rot ?? [0, 0, 0]));
  for (const mesh of meshes) {
    const s = mesh.skeleton;
    s.bones.forEach((b, i) => {
      const j = b === root ? 0 : b === jaw ? 1 : -1;
      if (j >= 0) s.boneInverses[i].makeTranslation(-J[j].x, -J[j].y, -J[j].z);
    });
  }
  return weights;
}
