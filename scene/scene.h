// The scene model shared by caustic-bake and caustic-render. Everything here is in world space
// and SI-like units: lengths in scene units (metres by convention), intensity in W/sr.
// Loading and validation live in scene_json.{h,cpp}; the format is documented in
// docs/scene-format.md.
#pragma once
#include "dispersion.h"
#include "spectrum.h"
#include "vec.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace caustic {

// Version 2 adds participating media (scene/medium.h), version 3 dispersion and light spectra
// (scene/dispersion.h, scene/spectrum.h); older files are read as before.
inline constexpr int kSceneFormatVersion = 3;

// The smallest voxel size: OpenVDB's transform refuses scales whose cube is below 3e-15 ("Non-zero
// scale values required"); 1.5e-5^3 = 3.4e-15. The scene loader refuses smaller bake.voxel_size,
// and caustic-render caustics files with smaller voxels.
inline constexpr double kMinVoxelSize = 1.5e-5;

// A light (docs/scene-format.md, "Lights"). Per-channel emission is intensity * colour.
//  * Point: isotropic, at `position`; intensity in W/sr.
//  * Spot: a point light restricted to a cone about `direction`, with glTF KHR_lights_punctual's
//    smooth falloff (spotFactor); intensity in W/sr on the axis.
//  * Directional (a sun): parallel light travelling along `direction` from outside the scene;
//    intensity is the irradiance in W/m^2 on a plane perpendicular to it.
enum class LightType { Point, Spot, Directional };

struct Light {
  std::string name;
  LightType type = LightType::Point;
  Vec3 position{0.0};               // point and spot
  Vec3 direction{0.0, 0.0, -1.0};   // spot: the cone's axis; directional: where the light goes (unit)
  double intensity = 1.0;           // W/sr (point, spot) or W/m^2 (directional)
  Rgb colour{1.0};
  // What it emits per wavelength, for dispersion (scene/spectrum.h): the basis spectrum of
  // `colour` (Kind::Rgb), or a blackbody or table, whose colour `colour` then is
  // (spectrumColour, mean component 1).
  LightSpectrum spectrum;
  double innerConeRadians = 0.0;    // spot: full intensity within this angle of the axis
  double outerConeRadians = 0.25 * 3.14159265358979323846;  // spot: no light beyond this angle
  // Spot: the least cos(inner) - cos(outer) the falloff's ramp is given. glTF KHR_lights_punctual's
  // recommended implementation clamps it at 0.001 (kGltfConeWidthFloor), so a cone narrower than
  // about 2.6 degrees never reaches its intensity, even on its axis; glTF scenes keep that. Native
  // scenes do not clamp (0): the on-axis intensity is `intensity` for any cone (issue 30, item 6).
  double coneWidthFloor = 0.0;
  Rgb intensityRgb() const { return colour * intensity; }
  bool isDirectional() const { return type == LightType::Directional; }

  static constexpr double kGltfConeWidthFloor = 0.001;

  // The spot's falloff ramp, 1 / max(floor, cos(inner) - cos(outer)) (a width of 1e-12 at least,
  // so a cone whose two angles round to one cosine is a hard edge, never 0 * infinity).
  double spotRampScale() const {
    const double width = std::cos(innerConeRadians) - std::cos(outerConeRadians);
    return 1.0 / std::max({coneWidthFloor, width, 1e-12});
  }
  // The spot's angular attenuation towards unit direction `d` from the light, glTF
  // KHR_lights_punctual's smooth falloff (its README, "Inner and Outer Cone Angles"):
  //   s = spotRampScale(),  t = clamp((d.axis - cos(outer)) s, 0, 1),  t^2.
  // 1 for point and directional lights.
  double spotFactor(const Vec3& d) const {
    if (type != LightType::Spot) return 1.0;
    const double cosOuter = std::cos(outerConeRadians);
    const double t = std::clamp((d.dot(direction) - cosOuter) * spotRampScale(), 0.0, 1.0);
    return t * t;
  }
};

enum class MaterialKind { Diffuse, Mirror, Dielectric };

struct Material {
  std::string name;
  MaterialKind kind = MaterialKind::Diffuse;
  Rgb albedo{0.8};      // diffuse: Lambertian albedo
  Rgb reflectance{1.0}; // mirror: reflectance per channel
  double ior = 1.5;     // dielectric: index of refraction relative to the surrounding medium (air)
  // Dielectric: Beer-Lambert absorption inside (issue 13, absorbing glass), in glTF
  // KHR_materials_volume's terms: light that travels attenuationDistance (scene units) through
  // the material keeps attenuationColour of itself, so sigma_a = -ln(colour) / distance per band.
  // The defaults (white, infinite distance) are clear glass.
  Rgb attenuationColour{1.0};
  double attenuationDistance = std::numeric_limits<double>::infinity();
  // Dielectric: the index as a function of wavelength (scene/dispersion.h); `ior` is then its
  // value at the Fraunhofer d line. Model::None: the same `ior` at every wavelength.
  Dispersion dispersion;
  bool dispersive() const { return kind == MaterialKind::Dielectric && dispersion.dispersive(); }
  // The index at `nm` (nm <= 0: the d line, `ior`).
  double iorAt(double nm) const { return dispersive() && nm > 0.0 ? dispersion.ior(nm) : ior; }
  bool isSpecular() const { return kind != MaterialKind::Diffuse; }
  // An index-matched boundary (the "interface" material, or any non-dispersive dielectric of
  // index 1): light crosses it unbent and unreflected, so crossing it only changes the region
  // (scene/medium.h) and is not a specular event (issue 32: it starts no beam).
  bool indexMatched() const { return kind == MaterialKind::Dielectric && !dispersive() && ior == 1.0; }
  bool absorbs() const {
    return kind == MaterialKind::Dielectric && std::isfinite(attenuationDistance) && attenuationColour != Rgb(1.0);
  }
  // sigma_a per band, 1/scene unit (0 for clear glass).
  Rgb absorption() const {
    if (!absorbs()) return Rgb(0.0);
    return Rgb(-std::log(attenuationColour.r()), -std::log(attenuationColour.g()), -std::log(attenuationColour.b())) /
           attenuationDistance;
  }
  // exp(-sigma_a length) per band: what a path of that length inside keeps.
  Rgb transmittance(double length) const {
    if (!absorbs()) return Rgb(1.0);
    const Rgb s = absorption();
    return Rgb(std::exp(-s.r() * length), std::exp(-s.g() * length), std::exp(-s.b() * length));
  }
};

// A homogeneous participating medium (issue 13, scene/medium.h): absorption and scattering
// coefficients per band (1/scene unit) and the Henyey-Greenstein anisotropy g in (-1, 1). It fills
// the scene's air (Scene::sceneMedium) or the inside of a closed dielectric shape (Shape::medium).
// Heterogeneous (scene/density_field.h): with a density field the coefficients are per unit
// density, sigma(x) = sigma * density(x), and integrals along rays use steps of densityStep.
class DensityField;
struct Medium {
  std::string name;
  Rgb absorption{0.0};  // sigma_a
  Rgb scattering{0.0};  // sigma_s
  double g = 0.0;
  std::shared_ptr<const DensityField> density;  // null: homogeneous
  double densityStep = 0.0;                     // world units (with a density)
};

enum class ShapeKind { Sphere, Disk, TriangleMesh };

// A world-space triangle mesh. Quads, boxes and OBJ meshes all become one.
struct TriangleMesh {
  std::vector<Vec3> positions;
  std::vector<Vec3> normals;  // per vertex, empty when the mesh is flat shaded
  // Per-vertex texture coordinates (u, v) in glTF's convention (u to the right, v down: v = 0 is
  // the top row of an image), empty when the mesh has none. Quads get (a, b) of
  // corner + a edge1 + b edge2; glTF meshes TEXCOORD_0; OBJ meshes their vt (v flipped to 1 - vt,
  // OBJ's v points up). Used for lightmaps (bake/lightmap.h).
  std::vector<std::array<double, 2>> uvs;
  std::vector<std::array<uint32_t, 3>> triangles;
  std::size_t droppedDegenerateTriangles = 0;  // zero-area triangles removed on load (OBJ meshes)
};

// Zero-area triangles: |e1 x e2| <= kDegenerateTriangleArea |e1| |e2|.
inline constexpr double kDegenerateTriangleArea = 1e-14;

// Removes the mesh's zero-area triangles and the vertices only they used, adding their count to
// droppedDegenerateTriangles (both loaders, native and glTF). Returns false, leaving the mesh as
// it was, if a triangle's area is not finite (the caller reports where).
bool dropDegenerateTriangles(TriangleMesh& mesh);

// One shape. Spheres and disks are analytic and intersected exactly in object space;
// objectToWorld may be any invertible affine transform.
struct Shape {
  std::string name;
  // glTF: the name of the node that places the shape (Blender's object name, as the outliner shows
  // it; the shape's own name is MESH/PRIMITIVE); empty for native shapes and unnamed nodes.
  std::string objectName;
  ShapeKind kind = ShapeKind::Sphere;
  int material = 0;  // index into Scene::materials
  int medium = -1;   // index into Scene::media: what fills the inside of this dielectric (-1: its material's own absorption)
  // Sphere: centre and radius in object space. Disk: centre, unit normal and radius in object space.
  Vec3 center{0.0};
  double radius = 1.0;
  Vec3 normal{0.0, 0.0, 1.0};
  Mat4 objectToWorld = Mat4::identity();
  Mat4 worldToObject = Mat4::identity();
  // TriangleMesh only, already in world space: the shape's transform has been applied to it, and
  // objectToWorld/worldToObject are kept for reference only (do not apply them again).
  TriangleMesh mesh;
};

struct Camera {
  Vec3 eye{0.0, -5.0, 2.0};
  Vec3 lookAt{0.0};
  Vec3 up{0.0, 0.0, 1.0};
  double fovYDegrees = 40.0;  // vertical field of view
  int width = 512;
  int height = 512;
};

struct Bounds {
  Vec3 min{0.0};
  Vec3 max{0.0};
  // No volume (a point or a flat box is empty too).
  bool empty() const { return !(min.x() < max.x() && min.y() < max.y() && min.z() < max.z()); }

  // Accumulating bounds: start from none(), grow by points and boxes; a single point or a flat
  // box is kept (hasPoints), unlike empty().
  static Bounds none() { return {Vec3(std::numeric_limits<double>::infinity()), Vec3(-std::numeric_limits<double>::infinity())}; }
  bool hasPoints() const { return min.x() <= max.x() && min.y() <= max.y() && min.z() <= max.z(); }
  void grow(const Vec3& p) {
    min = minComponent(min, p);
    max = maxComponent(max, p);
  }
  void grow(const Bounds& b) {
    if (b.hasPoints()) grow(b.min), grow(b.max);
  }
};

// World-space bounds of one shape (spheres and disks: the transformed object-space box).
Bounds worldBounds(const Shape& shape);

// Auto: the wavefront model in sections where it is well conditioned (no focus inside, the rays'
// flux densities within a factor kAutoWavefrontSpread of each other), else the triangle-area model
// (section_raster.cpp).
enum class FluxModel { TriangleArea, Wavefront, Auto };

// Issue 30, item 1: bake.quality (caustic-bake --quality). Fixed: the light image refines to
// bake.light_image_max_level. The others choose each light's maximum level from the voxel size
// (bake/light_image_levels.h): the least level at which a finest light-image cell, at the
// distance of the farthest specular shape it lights, is at most qualityCellVoxels voxels wide.
enum class LightImageQuality { Fixed, Draft, Default, Final };
// Finest-cell width in voxels per quality (0 for Fixed); measured error and time per quality:
// docs/design-measurements.md, "Quality presets".
inline double qualityCellVoxels(LightImageQuality q) {
  switch (q) {
    case LightImageQuality::Draft: return 2.0;
    case LightImageQuality::Default: return 1.0;
    case LightImageQuality::Final: return 0.25;
    default: return 0.0;
  }
}
inline const char* qualityName(LightImageQuality q) {
  switch (q) {
    case LightImageQuality::Draft: return "draft";
    case LightImageQuality::Default: return "default";
    case LightImageQuality::Final: return "final";
    default: return "fixed";
  }
}

struct BakeSettings {
  bool autoBounds = true;
  Bounds bounds;              // used when autoBounds is false
  double voxelSize = 0.02;    // world units
  int lightImageResolution = 64;  // base cells per cube-face edge (level 0 of the quadtree)
  int lightImageMaxLevel = 0;     // refinement levels beyond the base (paper 2.1); 0: uniform
  // Not Fixed: each light's maximum level comes from the voxel size instead (LightImageQuality);
  // the glTF default is Default, a native scene's Fixed unless its bake object gives "quality".
  LightImageQuality quality = LightImageQuality::Fixed;
  double refineAngleDegrees = 10.0;  // refine while directions after an event differ more
  double refineFluxRatio = 0.5;     // refine while a cell's two triangles' flux densities differ more
  // Refine while a path's throughput times the relative variation of its flux density over a
  // cell's four corners at the receiver exceeds this (0: off); see RefinementSettings.
  double refineFluxVariation = 0.02;
  double maxBeamWidthVoxels = 16.0; // refine while a beam's node triangle is wider than this (a bound, not the criterion)
  double minBeamWidthVoxels = 1.0;  // refine by direction or flux only while a beam is wider than this
  // Extra subdivisions, beyond the quadtree, of light-image triangles whose rays disagree on the
  // object path (silhouettes, shadow edges); what is still incoherent after them is dropped.
  int edgeRefineLevels = 3;
  // Where one boundary cuts off one corner of such a triangle, both edges from that corner are
  // bisected this many times for the crossing; the sliver left between the two sides, 2^-n of an
  // edge wide, is what is dropped.
  int boundaryBisections = 12;
  // Flux density cutoff (paper 5.2), relative to the scene's peak: a beam is not rasterized past
  // the point where it stays fainter (unless it reconverges); 0 keeps everything.
  double fluxCutoff = 0.0;
  // Flux density of smooth beam slabs (paper section 3): the triangle area, or the barycentric
  // interpolation of the rays' wavefronts.
  FluxModel fluxModel = FluxModel::TriangleArea;
  // Refine light-image cells while the two flux models disagree by more than this fraction at a
  // beam's receiver (0: off); the a-posteriori error estimate of section 3 driving section 2.1.
  double tolerance = 0.0;
  // Weak-branch coarsening (bake/adaptive_light_image.h): path-tree branches whose throughput
  // stays below this over a refined light-image cell are rasterized once over the cell (0: off).
  double weakBranchThroughput = 0.2;
  // Inside media that scatter, the sections of branches carrying less than 1% of the light's power
  // (bake/weak_media_grid.h) are rasterized on voxels this many times larger and interpolated
  // trilinearly onto the grid (1: off, every section on the grid's own voxels).
  int weakMediaCoarsening = 2;
  // The object-path criterion of the light image refines a cell only for paths that carry at
  // least this throughput at one of its corners (0: every path).
  double refinePathThroughput = 0.0;
  int maxSpecularEvents = 8;  // reflections + refractions along one path
  // Dispersion (issue 14): where a beam meets its first dispersive refraction it splits into
  // beams for this many wavelengths, evenly spaced over [wavelengthMinNm, wavelengthMaxNm] with
  // both ends; between neighbouring samples its flux is spread continuously over the wavelengths
  // (bake/spectral_sections.h). Unused in scenes without dispersive dielectrics.
  int wavelengthSamples = 8;
  double wavelengthMinNm = kVisibleMinNm, wavelengthMaxNm = kVisibleMaxNm;
  // False: each sample deposits its own section for the wavelengths nearest it (the bands the
  // continuous spread removes; for comparison).
  bool spreadWavelengths = true;
  // Terminal sections extend this many voxels (along the receiver normal) past the receiver (Fig. 8):
  // half a voxel beyond the default band, so that no band voxel centre lies on the end cap.
  double receiverExtension = 2.5;
  // Without participating media only voxels within this distance (in voxels) of a diffuse
  // receiver are stored and rasterized; 0 stores the full volume.
  double narrowBandVoxels = 2.0;
  double memoryLimitGiB = 8.0;     // refuse bakes whose grid estimate exceeds this
  // Issue 32: light that has only crossed index-matched boundaries (Material::indexMatched) is
  // direct light, the renderer's, and is not stored; true keeps the earlier behaviour, where
  // crossing such a boundary starts a beam, so the grids carry the direct light inside bounded
  // media too (metadata caustic_direct_light_stored; the renderer then adds none of it itself).
  bool storeDirectLightInMedia = false;
};

struct RenderSettings {
  int maxEyeDepth = 8;     // mirror/glass bounces followed by eye rays
  int samplesPerPixel = 1; // jittered, fixed seed
  double exposure = 0.0;   // stops, applied to the PNG only
  Rgb background{0.0};
};

// The frame of an animation a scene was loaded at (caustic-bake --frames, bake/frames.h): the
// frame number and the time it stands for, timeSeconds = number / framesPerSecond, the time at
// which a glTF file's animations are sampled (scene/gltf_animation.h). Grid metadata caustic_frame,
// caustic_frame_time, caustic_frame_rate.
struct SceneFrame {
  int number = 0;
  double framesPerSecond = 24.0;
  double timeSeconds = 0.0;
  static SceneFrame at(int number, double framesPerSecond) { return {number, framesPerSecond, double(number) / framesPerSecond}; }
};

struct Scene {
  std::string sourcePath;  // the file it was loaded from, for messages
  // Every file the loaders read for this scene (the scene file, OBJ meshes, glTF buffers and images,
  // density grids, a --settings file), as they were opened: no output may name one of them
  // (checkOutputPaths, scene/atomic_write.h).
  std::vector<std::string> inputFiles;
  std::vector<Light> lights;
  std::vector<Material> materials;
  std::vector<Shape> shapes;
  std::vector<Medium> media;
  int sceneMedium = -1;  // index into media: what fills the air outside every dielectric (-1: clear air)
  Camera camera;
  BakeSettings bake;
  RenderSettings render;
  // The input's up axis and how it was turned into the scene's +Z up (grid metadata
  // caustic_up_axis, caustic_source_up_axis, caustic_axis_conversion): "z" and "" for native
  // scenes; glTF is +Y up and converted by (x, y, z) -> (x, -z, y) (scene/gltf_units.h).
  std::string sourceUpAxis = "z";
  std::string axisConversion;
  // False when `bake` is not the scene file's own: derived from the scene's size (glTF) or
  // replaced by caustic-bake's --settings/--voxel-size. caustic-render then takes the voxel size
  // and bounds from the caustics file instead of comparing them (the scene hash is still compared).
  bool bakeSettingsFromScene = true;
  // Set when the scene is one frame of a sequence (caustic-bake --frames); empty for a still.
  std::optional<SceneFrame> frame;

  const Material& materialOf(int shapeIndex) const { return materials[shapes[shapeIndex].material]; }
  Bounds geometryBounds() const;  // world bounds of all shapes
};

}  // namespace caustic
