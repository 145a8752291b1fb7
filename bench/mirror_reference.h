// Analytic reference for a flat mirror (issue "Run time against error", part 3): the fluence of the
// light a planar mirror reflects is that of the image source L' (the light mirrored in the mirror
// plane) attenuated by the reflectance,
//     phi(P) = mean_rgb(rho * I) / |P - L'|^2,
// wherever the segment L' -> P crosses the mirror at X, the light reaches X unoccluded, and P lies
// on the reflected ray from X no farther than its first hit (a diffuse hit extended by
// bake.receiverExtension voxels, as the baker's terminal sections, paper Fig. 8). The voxel value
// is the box average of phi over the voxel, by quasi-Monte Carlo on K^3 Halton points; the
// indicator is discontinuous at the beam's outline, where that errs by about 1/K^3 of an outline
// voxel's value for a straight edge (a K^3 midpoint grid would err by up to 1/(2K) for edges
// aligned with the grid).
//
// It applies to scenes with one point light and one specular shape, a planar mirror mesh (a quad
// or any flat triangle mesh), with maxSpecularEvents >= 1; other light reaching the voxels (a
// second bounce) is absent by construction there.
#pragma once
#include "scene/ray_tracer.h"
#include "scene/scene.h"

#include <openvdb/openvdb.h>

namespace caustic::bench {

// The default reference uses K^3 points per voxel with this K.
inline constexpr int kMirrorReferenceSamplesPerAxis = 8;

// True if the scene has the form above (`why` says what does not fit otherwise).
bool hasFlatMirrorReference(const Scene& scene, std::string* why = nullptr);

// The box-averaged fluence grid (voxel size bake.voxelSize, the baker's explicit bounds or the
// geometry bounds padded, the narrow band when bake.narrowBandVoxels > 0), with the caustics grid
// transform. Throws InputError when the scene does not fit (hasFlatMirrorReference).
openvdb::FloatGrid::Ptr flatMirrorFluence(const Scene& scene, const RayTracer& tracer,
                                          int samplesPerAxis = kMirrorReferenceSamplesPerAxis, int threads = 0);

}  // namespace caustic::bench
