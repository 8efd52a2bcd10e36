export * from "three";
export { GLTFLoader } from "three/examples/jsm/loaders/GLTFLoader.js";
export { OrbitControls } from "three/examples/jsm/controls/OrbitControls.js";
export { clone as cloneSkinned } from "three/examples/jsm/utils/SkeletonUtils.js";
