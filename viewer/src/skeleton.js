// The joint set as the server's hello describes it, and what both views draw from it.

// Colours shared by the 3D view and the 2D overlays (CSS --left / --right in style.css).
export const COLORS = {
  left: '#4fc3f7',
  right: '#ffa94d',
  centre: '#e6e8ec',
  invalid: '#5c6370',
};

// 'left', 'right' or 'centre', from UnrealEgo's naming (foot_l, upperarm_r, ...).
export function sideOf(name) {
  if (/_l$/.test(name)) return 'left';
  if (/_r$/.test(name)) return 'right';
  return 'centre';
}

// The skeleton of a hello message: names, sides and the bones to draw as [child, parent] pairs.
// Bones come from the parents (the root is its own parent and has none), so the head-to-neck bone
// is drawn too; the hello's `limbs` list leaves it out.
export function skeletonFromHello(hello) {
  const joints = Array.isArray(hello.joints) ? hello.joints : [];
  const names = joints.map((j, i) => (typeof j.name === 'string' ? j.name : `joint_${i}`));
  const parents = joints.map((j, i) => (Number.isInteger(j.parent) ? j.parent : i));
  const bones = [];
  parents.forEach((parent, child) => {
    if (parent !== child && parent >= 0 && parent < joints.length) bones.push([child, parent]);
  });
  return {
    names,
    parents,
    sides: names.map(sideOf),
    bones,
    // A bone takes the colour of its child's side, except the ones that cross the body's midline.
    boneSides: bones.map(([child, parent]) => (sideOf(names[parent]) === 'centre' &&
      sideOf(names[child]) !== 'centre' ? 'centre' : sideOf(names[child]))),
  };
}
