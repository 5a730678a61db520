#pragma once
// UnrealEgo's published fisheye calibration (reference §3.1), used only as golden values in
// tests. The project does not ship the calibration file itself.

#include <string>

#include <ego3dpose/core/camera.hpp>

namespace ego3dpose::test {

inline OcamCamera::Params unrealego_params() {
  OcamCamera::Params p;
  p.width = 1024;
  p.height = 1024;
  p.poly_cam2world = {-516.7691300636768, 0.0, 0.001827567433476, -0.000009458375642153957,
                      4.460350926140045e-8, -9.434841474792276e-11, 8.099831344095236e-14};
  p.poly_world2cam = {541.084422,  133.996745,  -53.833198, 60.96083,    -24.78051,
                      12.451492,   -30.240511,  26.90122,   116.38499,   -133.991117,
                      -141.904687, 184.05592,   107.45616,  -125.552875, -55.66342,
                      44.209519,   18.234651,   -6.410899,  -2.737066};
  // Code order: u centre = image_center[1].
  p.center_u = 510.8730105600536;
  p.center_v = 511.1183388444314;
  p.c = 0.999997845608931;
  p.d = -0.00003641214346960503;
  p.e = -0.0000492182252254407;
  p.convention = OcamCamera::Convention::kUnrealEgo;
  p.image_circle_radius = 512;
  return p;
}

// The same calibration in UnrealEgo's JSON layout.
inline std::string unrealego_calibration_json() {
  return R"({
  "name": "unreal_ego_pose",
  "size": [1024, 1024],
  "imageCircleRadius": 512,
  "image_center": [511.1183388444314, 510.8730105600536],
  "polynomialC2W": [-516.7691300636768, 0, 0.001827567433476, -0.000009458375642153957,
                    4.460350926140045e-8, -9.434841474792276e-11, 8.099831344095236e-14],
  "polynomialW2C": [541.084422, 133.996745, -53.833198, 60.96083, -24.78051, 12.451492,
                    -30.240511, 26.90122, 116.38499, -133.991117, -141.904687, 184.05592,
                    107.45616, -125.552875, -55.66342, 44.209519, 18.234651, -6.410899,
                    -2.737066],
  "affine": [0.999997845608931, -0.00003641214346960503, -0.0000492182252254407]
})";
}

}  // namespace ego3dpose::test
