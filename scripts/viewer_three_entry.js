// The parts of three.js the sort3d viewer uses, bundled into one minified IIFE (global THREE) by
// scripts/build_viewer_three.sh. Only this list is bundled (tree shaking keeps the file small).
export {
  AmbientLight, ArrowHelper, AxesHelper, BoxGeometry, BufferAttribute, BufferGeometry, Color,
  DirectionalLight, DoubleSide, DynamicDrawUsage, EdgesGeometry, Float32BufferAttribute, GridHelper, Group,
  InstancedBufferAttribute, InstancedMesh, Line, LineBasicMaterial, LineLoop, LineSegments, Matrix4,
  Mesh, MeshBasicMaterial, MeshLambertMaterial, Object3D, PerspectiveCamera, Points, PointsMaterial,
  Quaternion, Raycaster, REVISION, Scene, Vector2, Vector3, WebGLRenderer,
} from 'three';
export { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';
