#include <gtest/gtest.h>
#include <opencv2/core/persistence.hpp>

#include <ego3dpose/core/calibration_io.hpp>

#include "support/temp_dir.hpp"
#include "support/unrealego_fixture.hpp"

namespace ego3dpose {
namespace {

std::string calibration_error(const std::function<void()>& f) {
  try {
    f();
  } catch (const CalibrationError& e) {
    return e.what();
  }
  return "";
}

TEST(UnrealEgoCalibration, LoadsTheJsonLayoutWithCodeCentreOrder) {
  test::TempDir dir;
  const auto path = dir.write("fisheye.calibration.json", test::unrealego_calibration_json());
  const auto camera = load_unrealego_calibration(path);
  EXPECT_EQ(camera->width(), 1024);
  EXPECT_EQ(camera->params().convention, OcamCamera::Convention::kUnrealEgo);
  const auto proj = camera->project({10, 20, 30});
  EXPECT_NEAR(proj.pixel.x(), 648.086878, 1e-5);
  EXPECT_NEAR(proj.pixel.y(), 785.533435, 1e-5);
}

TEST(UnrealEgoCalibration, ReadmeCentreOrderSwapsTheCentre) {
  test::TempDir dir;
  const auto path = dir.write("c.json", test::unrealego_calibration_json());
  const auto code = load_unrealego_calibration(path);
  const auto readme = load_unrealego_calibration(path, {OcamCamera::CenterOrder::kReadme});
  const Eigen::Vector2d shift = readme->principal_point() - code->principal_point();
  EXPECT_NEAR(shift.x(), 0.245328, 1e-5);  // the 0.245 px caveat of reference §3.2
  EXPECT_NEAR(shift.y(), -0.245328, 1e-5);
}

TEST(UnrealEgoCalibration, MalformedFilesNameFileAndField) {
  test::TempDir dir;
  std::string json = test::unrealego_calibration_json();
  const auto no_affine =
      dir.write("a.json", json.replace(json.find("\"affine\""), 8, "\"affinity\""));
  std::string msg = calibration_error([&] { load_unrealego_calibration(no_affine); });
  EXPECT_NE(msg.find(no_affine + ": affine is missing"), std::string::npos) << msg;

  const auto bad_size = dir.write("b.json", R"({"size": [1024], "image_center": [1, 2]})");
  msg = calibration_error([&] { load_unrealego_calibration(bad_size); });
  EXPECT_NE(msg.find("size needs exactly 2 values"), std::string::npos) << msg;

  const auto not_json = dir.write("c.json", "{ size: ");
  msg = calibration_error([&] { load_unrealego_calibration(not_json); });
  EXPECT_NE(msg.find(not_json + ": not valid JSON"), std::string::npos) << msg;

  // Found by fuzz_calib_unrealego: a number too large for a double escaped as out_of_range.
  const auto overflow = dir.write("d.json", R"({"size": [1e999, 1]})");
  msg = calibration_error([&] { load_unrealego_calibration(overflow); });
  EXPECT_NE(msg.find(overflow + ": not valid JSON"), std::string::npos) << msg;

  msg = calibration_error([&] { load_unrealego_calibration(dir.file("missing.json")); });
  EXPECT_NE(msg.find("cannot open"), std::string::npos) << msg;
}

// An OCamCalib calib_results.txt with the UnrealEgo polynomials, in OCamCalib's own frame.
std::string ocamcalib_text() {
  const auto p = test::unrealego_params();
  std::string s = "#polynomial coefficients for the DIRECT mapping function\n\n";
  s += std::to_string(p.poly_cam2world.size());
  for (double a : p.poly_cam2world)
    s += " " + std::to_string(a);
  s += "\n\n#polynomial coefficients for the inverse mapping function\n\n";
  char buf[64];
  s += std::to_string(p.poly_world2cam.size());
  for (double b : p.poly_world2cam) {
    std::snprintf(buf, sizeof buf, " %.9f", b);
    s += buf;
  }
  s += "\n\n#center: \"row\" and \"column\", starting from 0 (C convention)\n\n";
  s += "500.25 640.75\n\n#affine parameters \"c\", \"d\", \"e\"\n\n1.0002 0.0001 -0.0003\n\n";
  s += "#image size: \"height\" and \"width\"\n\n1024 1280\n";
  return s;
}

TEST(OcamCalibText, LoadsTheFiveDataLines) {
  test::TempDir dir;
  const auto path = dir.write("stereo_c00_f_calibration.txt", ocamcalib_text());
  const auto camera = load_ocamcalib_txt(path);
  EXPECT_EQ(camera->width(), 1280);
  EXPECT_EQ(camera->height(), 1024);
  EXPECT_EQ(camera->params().convention, OcamCamera::Convention::kOCamCalib);
  EXPECT_NEAR(camera->principal_point().x(), 640.75, 1e-12);  // column
  EXPECT_NEAR(camera->principal_point().y(), 500.25, 1e-12);  // row
  // A point right of the axis lands right of the centre, one below lands below.
  EXPECT_GT(camera->project({0.3, 0.0, 1.0}).pixel.x(), 700);
  EXPECT_GT(camera->project({0.0, 0.3, 1.0}).pixel.y(), 560);
}

TEST(OcamCalibText, MalformedFilesNameLineAndField) {
  test::TempDir dir;
  std::string text = ocamcalib_text();
  const auto bad_number = dir.write("a.txt", text.replace(text.find("1.0002"), 6, "1.0x02"));
  std::string msg = calibration_error([&] { load_ocamcalib_txt(bad_number); });
  EXPECT_NE(msg.find(bad_number + ":15: affine (c, d, e): '1.0x02' is not a number"),
            std::string::npos)
      << msg;

  std::string t2 = ocamcalib_text();
  const auto bad_count = dir.write("b.txt", t2.replace(0, t2.find('\n') + 2, "#direct\n\n9"));
  msg = calibration_error([&] { load_ocamcalib_txt(bad_count); });
  EXPECT_NE(msg.find("cam2world polynomial: the first number must be the count"), std::string::npos)
      << msg;

  // Found by fuzz_calib_ocam: a huge count was cast to an integer (undefined behaviour).
  const auto huge = dir.write("d.txt", "8e19 1\n1 1\n1 1\n1 0 0\n10 10\n");
  msg = calibration_error([&] { load_ocamcalib_txt(huge); });
  EXPECT_NE(msg.find("the first number must be the count"), std::string::npos) << msg;

  // Found by the 10-minute fuzz run: an image size beyond int was cast (undefined behaviour).
  for (const char* size : {"5.01111e+15 1280", "1024 1e300", "1024.5 1280", "0 1280"}) {
    std::string t3 = ocamcalib_text();
    const auto big = dir.write("e.txt", t3.replace(t3.find("1024 1280"), 9, size));
    msg = calibration_error([&] { load_ocamcalib_txt(big); });
    EXPECT_NE(msg.find(big + ":19: image size"), std::string::npos) << size << ": " << msg;
  }

  const auto truncated = dir.write("c.txt", "#a\n\n2 1 2\n\n#b\n\n2 3 4\n");
  msg = calibration_error([&] { load_ocamcalib_txt(truncated); });
  EXPECT_NE(msg.find("centre (row, column) is missing"), std::string::npos) << msg;
}

TEST(OpenCvFisheyeYaml, LoadsWhatFileStorageWrites) {
  test::TempDir dir;
  const auto path = dir.file("fisheye.yaml");
  {
    cv::FileStorage fs(path, cv::FileStorage::WRITE);
    fs << "image_width" << 1280 << "image_height" << 1024;
    fs << "camera_matrix" << cv::Mat(cv::Matx33d(310.5, 0.2, 640.1, 0, 311.5, 511.9, 0, 0, 1));
    fs << "distortion_coefficients" << cv::Mat(cv::Vec4d(0.01, -0.002, 0.0003, -0.00004));
  }
  const auto camera = load_opencv_fisheye_yaml(path);
  EXPECT_EQ(camera->width(), 1280);
  EXPECT_DOUBLE_EQ(camera->params().fx, 310.5);
  EXPECT_DOUBLE_EQ(camera->params().skew, 0.2 / 310.5);
  EXPECT_DOUBLE_EQ(camera->params().k4, -0.00004);
  EXPECT_DOUBLE_EQ(camera->principal_point().y(), 511.9);
}

TEST(OpenCvFisheyeYaml, MalformedFilesNameTheField) {
  test::TempDir dir;
  const auto no_d = dir.write("a.yaml",
                              "%YAML:1.0\n---\nimage_width: 10\nimage_height: 10\ncamera_matrix: "
                              "!!opencv-matrix\n  rows: 3\n  cols: 3\n  dt: d\n  data: [1, 0, 5, "
                              "0, 1, 5, 0, 0, 1]\n");
  std::string msg = calibration_error([&] { load_opencv_fisheye_yaml(no_d); });
  EXPECT_NE(msg.find(no_d + ": distortion_coefficients or D is missing"), std::string::npos) << msg;
  const auto short_k =
      dir.write("b.yaml", "image_width: 10\nimage_height: 10\nK: [1, 2]\nD: [0, 0, 0, 0]\n");
  msg = calibration_error([&] { load_opencv_fisheye_yaml(short_k); });
  EXPECT_NE(msg.find("K must have 9 values, has 2"), std::string::npos) << msg;
}

// Every numeric value of every format must be a number a camera can have: NaN, infinities,
// zero or negative focal lengths, centres far off the image are refused naming file and field.
TEST(OpenCvFisheyeYaml, NonNumbersAndImpossibleValuesNameFileLineAndKey) {
  test::TempDir dir;
  const std::string head = "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\n";
  const std::string d = "distortion_coefficients: [0.01, 0, 0, 0]\n";
  auto k = [](const std::string& fx) {
    return "camera_matrix: !!opencv-matrix\n  rows: 3\n  cols: 3\n  dt: d\n  data: [" + fx +
           ", 0, 320, 0, 300, 240, 0, 0, 1]\n";
  };
  const auto abc = dir.write("abc.yaml", head + k("300") + d + "image_circle_radius: abc\n");
  std::string msg = calibration_error([&] { load_opencv_fisheye_yaml(abc); });
  EXPECT_NE(msg.find(abc + ":11: image_circle_radius must be a number, got 'abc'"),
            std::string::npos)
      << msg;
  const auto nan = dir.write("nan.yaml", head + k(".nan") + d);
  msg = calibration_error([&] { load_opencv_fisheye_yaml(nan); });
  EXPECT_NE(msg.find(nan + ":5: camera_matrix (fx) is not a finite number"), std::string::npos)
      << msg;
  const auto negative = dir.write("neg.yaml", head + k("-300") + d);
  msg = calibration_error([&] { load_opencv_fisheye_yaml(negative); });
  EXPECT_NE(msg.find("camera_matrix (fx) is -300 pixels; a focal length must be above 0"),
            std::string::npos)
      << msg;
  const auto inf_k = dir.write("inf.yaml", head + k("300") + "D: [0.01, .inf, 0, 0]\n");
  msg = calibration_error([&] { load_opencv_fisheye_yaml(inf_k); });
  EXPECT_NE(msg.find(inf_k + ":10: D (k) is not a finite number"), std::string::npos) << msg;
  const auto circle = dir.write("circle.yaml", head + k("300") + d + "image_circle_radius: 5000\n");
  msg = calibration_error([&] { load_opencv_fisheye_yaml(circle); });
  EXPECT_NE(msg.find("image_circle_radius is 5000 pixels; it must be 0 (none) up to 800"),
            std::string::npos)
      << msg;
}

TEST(OcamCalibText, NanAndInfinityAreRefusedOnTheirLine) {
  test::TempDir dir;
  std::string text = ocamcalib_text();
  const auto nan = dir.write("nan.txt", text.replace(text.find("1.0002"), 6, "nan"));
  std::string msg = calibration_error([&] { load_ocamcalib_txt(nan); });
  EXPECT_NE(msg.find(nan + ":15: affine (c, d, e): affine is not a finite number"),
            std::string::npos)
      << msg;
  std::string t2 = ocamcalib_text();
  const auto far = dir.write("far.txt", t2.replace(t2.find("500.25 640.75"), 13, "500.25 1e9"));
  msg = calibration_error([&] { load_ocamcalib_txt(far); });
  EXPECT_NE(msg.find(far + ":11: centre (row, column): center is 1e+09 pixels"), std::string::npos)
      << msg;
}

TEST(UnrealEgoCalibration, AnImpossibleValueNamesTheJsonKey) {
  test::TempDir dir;
  std::string json = test::unrealego_calibration_json();
  const auto radius = json.find("\"imageCircleRadius\"");
  ASSERT_NE(radius, std::string::npos) << json;
  const auto value = json.find(':', radius) + 1;
  json.replace(value, json.find_first_of(",}\n", value) - value, " 5000");
  const auto path = dir.write("big.json", json);
  const std::string msg = calibration_error([&] { load_unrealego_calibration(path); });
  EXPECT_NE(msg.find(path + ": imageCircleRadius is 5000 pixels; it must be 0 (none) up to 1448"),
            std::string::npos)
      << msg;
}

}  // namespace
}  // namespace ego3dpose
