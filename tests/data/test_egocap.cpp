// EgoCap's readers (3D .mddd, 2D dataset.txt, the training HDF5) and EgoCapSource, on fixtures
// written here in those formats; malformed inputs give errors naming the file and line/dataset.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>

#include <gtest/gtest.h>
#include <hdf5.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <unistd.h>

#include <ego3dpose/core/calibration_io.hpp>
#include <ego3dpose/core/skeleton.hpp>
#include <ego3dpose/data/egocap.hpp>
#include <ego3dpose/data/egocap_source.hpp>
#include <ego3dpose/data/unrealego_format.hpp>

namespace ego3dpose::data {
namespace {

namespace fs = std::filesystem;

fs::path scratch_dir() {
  return fs::temp_directory_path() / ("ego3dpose_egocap_" + std::to_string(::getpid()));
}

fs::path scratch(const std::string& name) {
  fs::create_directories(scratch_dir());
  return scratch_dir() / name;
}

// Removes the scratch folder after the last test.
class ScratchCleanup : public testing::Environment {
 public:
  void TearDown() override { fs::remove_all(scratch_dir()); }
};
testing::Environment* const kCleanup = testing::AddGlobalTestEnvironment(new ScratchCleanup);

// The message of the DatasetError `f` throws ("" when it throws none).
std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const DatasetError& e) {
    return e.what();
  }
  return "";
}

#define EXPECT_HAS(text, part) \
  EXPECT_NE(std::string(text).find(part), std::string::npos) << "'" << (text) << "'"

TEST(EgoCap, ReadsMdddInMetres) {
  const fs::path file = scratch("dataset3D.mddd");
  std::ostringstream good;
  good << "# EgoCap 3D\n";
  for (int f : {85, 86}) {
    good << f;
    for (int j = 0; j < 18; ++j)
      good << " " << 10 * j << " " << -20 * j << " " << 1000 + f;
    good << "\n";
  }
  std::ofstream(file) << good.str() << "\n87 1 2 3\n";
  EXPECT_HAS(error_of([&] { read_egocap_mddd(file.string()); }), file.string() + ":5: 4 numbers");
  // Without the bad line.
  std::ofstream(file) << good.str();
  const auto poses = read_egocap_mddd(file.string());
  ASSERT_EQ(poses.size(), 2u);
  EXPECT_EQ(poses[1].frame, 86);
  ASSERT_EQ(poses[1].joints_m.size(), static_cast<size_t>(egocap_skeleton().num_joints()));
  EXPECT_NEAR((poses[1].joints_m[3] - Eigen::Vector3d(0.03, -0.06, 1.086)).norm(), 0.0, 1e-12);
  fs::remove(file);
  EXPECT_HAS(error_of([&] { read_egocap_mddd(file.string()); }), file.string() + ": cannot open");
}

TEST(EgoCap, MdddSkipsAHeaderButNotTextAmongThePoses) {
  const fs::path file = scratch("header.mddd");
  std::string pose = "7";
  for (int j = 0; j < 54; ++j)
    pose += " " + std::to_string(j);
  std::ofstream(file) << "Skeletool Motion File V1.0\n1\n" << pose << "\n";
  ASSERT_EQ(read_egocap_mddd(file.string()).size(), 1u);
  std::ofstream(file) << pose << "\nSkeletool\n";
  EXPECT_HAS(error_of([&] { read_egocap_mddd(file.string()); }),
             file.string() + ":2: 'Skeletool' is not a number");
  std::ofstream(file) << "7.5" << pose.substr(1) << "\n";
  EXPECT_HAS(error_of([&] { read_egocap_mddd(file.string()); }), ":1: frame index is not");
}

TEST(EgoCap, MirrorSwapsSidesAndFlipsX) {
  std::vector<Eigen::Vector2d> pts;
  for (int j = 0; j < 18; ++j)
    pts.emplace_back(100 + j, 200 + j);
  const auto m = egocap_mirror_2d(pts, 1280);
  // left_shoulder (2) takes right_shoulder's (6) point, mirrored.
  const Skeleton& s = egocap_skeleton();
  EXPECT_EQ(s.joint(2).name, "left_shoulder");
  EXPECT_EQ(s.joint(6).name, "right_shoulder");
  EXPECT_DOUBLE_EQ(m[2].x(), 1280 - 106.0);
  EXPECT_DOUBLE_EQ(m[2].y(), 206.0);
  EXPECT_DOUBLE_EQ(m[0].x(), 1280 - 100.0);
  // Mirroring twice is the identity.
  const auto back = egocap_mirror_2d(m, 1280);
  for (int j = 0; j < 18; ++j)
    EXPECT_EQ(back[static_cast<size_t>(j)], pts[static_cast<size_t>(j)]);
  EXPECT_THROW(egocap_mirror_2d({}, 1280), DatasetError);
}

TEST(EgoCap, Cam1RunsEightyFiveFramesBehind) {
  static_assert(egocap_cam1_frame(3922) == 3837);
  EXPECT_EQ(kEgoCapCam1FrameOffset, 85);
}

// ---- dataset.txt -------------------------------------------------------------------------

// dataset.txt joint lines: joint j of camera c at half resolution (200 + 10j + c, 100 + 15j).
std::string joints_2d(int camera, int joints = 18) {
  std::ostringstream s;
  for (int j = 0; j < joints; ++j)
    s << j << " " << 200 + 10 * j + camera << " " << 100 + 15 * j << "\n";
  return s.str();
}

// One dataset.txt block (24 lines with 18 joints).
std::string block_2d(int example, const std::string& image, int camera, int joints = 18) {
  return "# " + std::to_string(example) + "\n" + image + "\n3\n512\n640\n" +
         std::to_string(joints) + "\n" + joints_2d(camera, joints);
}

TEST(EgoCap, Reads2DAnnotationsAtFullResolution) {
  const fs::path file = scratch("dataset.txt");
  std::ofstream(file) << block_2d(4586, "./images/S7_v003_cam0_frame-3922.jpg", 0) << "\n"
                      << block_2d(4587, "./images/S7_v003_cam1_frame-3837.jpg", 1)
                      << "#\n./images/other_cam0_frame_5.png\n3\n512\n640\n18\n"
                      << joints_2d(0);
  const auto a = read_egocap_2d(file.string());
  ASSERT_EQ(a.size(), 3u);
  EXPECT_EQ(a[0].example, 4586);
  EXPECT_EQ(a[0].image, "./images/S7_v003_cam0_frame-3922.jpg");
  EXPECT_EQ(a[0].subject, 7);
  EXPECT_EQ(a[0].camera, 0);
  EXPECT_EQ(a[0].frame, 3922);
  EXPECT_EQ(a[0].line, 1);
  EXPECT_EQ(a[0].dimensions, (std::array<int, 3>{3, 512, 640}));
  ASSERT_EQ(a[1].joints_px.size(), 18u);
  // (2·n1, 2·n2): n0 (the first number) is ignored.
  EXPECT_EQ(a[1].joints_px[4], Eigen::Vector2d(2 * (200 + 40 + 1), 2 * (100 + 60)));
  EXPECT_EQ(a[1].camera, 1);
  EXPECT_EQ(a[1].frame, egocap_cam1_frame(3922));
  EXPECT_EQ(a[1].line, 26);  // after 24 lines and a blank one
  EXPECT_EQ(a[2].example, -1);
  EXPECT_EQ(a[2].subject, -1);
  EXPECT_EQ(a[2].frame, 5);
}

TEST(EgoCap, Malformed2DFilesNameTheFileAndLine) {
  const fs::path file = scratch("bad_dataset.txt");
  const std::string good = block_2d(1, "./images/S7_v003_cam0_frame-100.jpg", 0);
  auto error_for = [&](const std::string& text) {
    std::ofstream(file) << text;
    return error_of([&] { read_egocap_2d(file.string()); });
  };
  auto replace_line = [&](int line, const std::string& with) {
    std::istringstream in(good);
    std::string out, l;
    for (int n = 1; std::getline(in, l); ++n)
      out += (n == line ? with : l) + "\n";
    return out;
  };
  const std::string f = file.string();
  // Truncated: the file ends after 10 of the 18 joint lines (line 16).
  EXPECT_HAS(error_for(good.substr(0, good.find("10 300"))),
             f + ":16: the file ends, but the frame of line 1 has 10 of 18 joint lines");
  EXPECT_HAS(error_for(good.substr(0, good.find("3\n512"))),
             f + ":2: the file ends, but the frame of line 1 has 0 of 3 dimension lines");
  EXPECT_HAS(error_for(replace_line(9, "2 220")), f + ":9: 2 numbers on a joint line");
  EXPECT_HAS(error_for(replace_line(9, "2 220 130 7")), f + ":9: 4 numbers on a joint line");
  EXPECT_HAS(error_for(replace_line(9, "2 abc 130")), f + ":9: 'abc' is not a finite number");
  EXPECT_HAS(error_for(replace_line(9, "2 nan 130")), f + ":9: 'nan' is not a finite number");
  EXPECT_HAS(error_for(replace_line(9, "2 220 inf")), f + ":9: 'inf' is not a finite number");
  EXPECT_HAS(error_for(replace_line(9, "2 1e999 130")), f + ":9: '1e999' is not a finite");
  EXPECT_HAS(error_for(replace_line(6, "17")), f + ":6: the frame has 17 joints; EgoCap has 18");
  EXPECT_HAS(error_for(replace_line(4, "tall")), f + ":4: expected the image height");
  EXPECT_HAS(error_for(replace_line(1, "# first")), f + ":1: a frame header is '#'");
  EXPECT_HAS(error_for(replace_line(2, "./images/picture.jpg")),
             f + ":2: cannot tell the camera and frame from the image name 'picture.jpg'");
  EXPECT_HAS(error_for(replace_line(2, "17")), f + ":2: expected the image path");
  // A frame with too few joint lines, and one with too many.
  std::string short_block = block_2d(1, "./images/S7_v003_cam0_frame-100.jpg", 0, 17);
  short_block.replace(short_block.find("\n17\n"), 4, "\n18\n");  // claims 18, has 17
  EXPECT_HAS(error_for(short_block + block_2d(2, "./images/S7_v003_cam0_frame-101.jpg", 0)),
             f + ":24: a new frame starts, but the frame of line 1 has 17 of 18 joint lines");
  EXPECT_HAS(error_for(good + "18 1 2\n"), f + ":25: expected '#' starting a frame");
  EXPECT_HAS(error_for("0 1 2\n" + good), f + ":1: expected '#' starting a frame");
  // The same subject, camera and frame twice.
  EXPECT_HAS(error_for(good + "\n" + block_2d(2, "./images/S7_v003_cam0_frame-0100.jpg", 0)),
             f + ":26: './images/S7_v003_cam0_frame-0100.jpg' repeats subject 7, camera 0, "
                 "frame 100 of line 1");
  fs::remove(file);
  EXPECT_HAS(error_of([&] { read_egocap_2d(file.string()); }), f + ": cannot open");
}

// ---- Ego_pose_stereo_cleaned.hdf5 -----------------------------------------------------------

struct H5Set {
  std::string name;
  hid_t file_type;  // e.g. H5T_IEEE_F32LE, H5T_STD_U16LE; H5I_INVALID_HID: a group
  std::vector<hsize_t> dims;
  std::vector<double> values;  // converted to file_type by libhdf5
};

void write_h5(const fs::path& file, const std::vector<H5Set>& sets) {
  const hid_t f = H5Fcreate(file.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  for (const H5Set& s : sets) {
    if (s.file_type == H5I_INVALID_HID) {  // a group of that name instead of a dataset
      H5Gclose(H5Gcreate2(f, s.name.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
      continue;
    }
    const hid_t space = H5Screate_simple(static_cast<int>(s.dims.size()), s.dims.data(), nullptr);
    const hid_t set =
        H5Dcreate2(f, s.name.c_str(), s.file_type, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    ASSERT_GE(set, 0);
    if (H5Tget_class(s.file_type) == H5T_STRING) {
      const std::string text(static_cast<size_t>(H5Tget_size(s.file_type) * s.dims[0]), 'x');
      EXPECT_GE(H5Dwrite(set, s.file_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, text.data()), 0);
    } else {
      EXPECT_GE(H5Dwrite(set, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, s.values.data()),
                0);
    }
    H5Dclose(set);
    H5Sclose(space);
  }
  H5Fclose(f);
}

// N frames: pose_2d(i, c, j) = (0.1 + 0.01 j + 0.1 c + 0.001 i, 0.2 + 0.02 j),
// pose_3d(i, j) = (10 j + i, −20 j, 1000 + i) mm, subjects 1, 1, 7, ..., frames (12 + i, 30 + i).
std::vector<H5Set> training_sets(hsize_t n) {
  H5Set pose_2d{"pose_2d", H5T_IEEE_F32LE, {n, 2, 18, 2}, {}};
  H5Set pose_3d{"pose_3d", H5T_IEEE_F64LE, {n, 18, 3}, {}};
  H5Set subject{"subject_index", H5T_STD_I32LE, {n}, {}};
  H5Set frame{"frame_index", H5T_STD_U16LE, {n, 2}, {}};
  for (hsize_t i = 0; i < n; ++i) {
    for (int c = 0; c < 2; ++c) {
      for (int j = 0; j < 18; ++j) {
        pose_2d.values.push_back(0.1 + 0.01 * j + 0.1 * c + 0.001 * static_cast<double>(i));
        pose_2d.values.push_back(0.2 + 0.02 * j);
      }
    }
    for (int j = 0; j < 18; ++j) {
      pose_3d.values.insert(pose_3d.values.end(), {10.0 * j + static_cast<double>(i), -20.0 * j,
                                                   1000.0 + static_cast<double>(i)});
    }
    subject.values.push_back(i == 2 ? 7 : 1);
    frame.values.insert(frame.values.end(),
                        {12.0 + static_cast<double>(i), 30.0 + static_cast<double>(i)});
  }
  return {pose_2d, pose_3d, subject, frame};
}

TEST(EgoCap, ReadsTheTrainingHdf5) {
  const fs::path file = scratch("train.hdf5");
  write_h5(file, training_sets(3));
  const auto frames = read_egocap_hdf5(file.string());
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_EQ(frames[2].subject, 7);
  EXPECT_EQ(frames[1].frame, (std::array<int, 2>{13, 31}));
  ASSERT_EQ(frames[1].joints_px[1].size(), 18u);
  // Normalised × (1280, 1024); float32 in the file.
  EXPECT_NEAR(frames[1].joints_px[1][4].x(), 1280 * (0.1 + 0.04 + 0.1 + 0.001), 1e-3);
  EXPECT_NEAR(frames[1].joints_px[1][4].y(), 1024 * (0.2 + 0.08), 1e-3);
  EXPECT_NEAR(frames[1].joints_px[0][4].x(), 1280 * (0.1 + 0.04 + 0.001), 1e-3);
  // mm → m, z negated.
  ASSERT_EQ(frames[1].joints_m.size(), 18u);
  EXPECT_NEAR((frames[1].joints_m[5] - Eigen::Vector3d(0.051, -0.1, -1.001)).norm(), 0, 1e-12);

  // Indices as floats holding whole numbers and subject_index as N×1 are accepted too.
  auto sets = training_sets(2);
  sets[2].dims = {2, 1};
  sets[3].file_type = H5T_IEEE_F64LE;
  write_h5(file, sets);
  EXPECT_EQ(read_egocap_hdf5(file.string())[1].frame[1], 31);
  EXPECT_EQ(H5Fget_obj_count(H5F_OBJ_ALL, H5F_OBJ_ALL), 0);
}

TEST(EgoCap, MalformedHdf5NamesTheFileAndDataset) {
  const fs::path file = scratch("bad.hdf5");
  const std::string f = file.string();
  auto error_for = [&](const std::vector<H5Set>& sets) {
    write_h5(file, sets);
    // Open identifiers (the test's own string type among them) before and after the read.
    const ssize_t open_before = H5Fget_obj_count(H5F_OBJ_ALL, H5F_OBJ_ALL);
    testing::internal::CaptureStderr();
    const std::string message = error_of([&] { read_egocap_hdf5(f); });
    // libhdf5's own error printing is off: nothing reaches stderr.
    EXPECT_EQ(testing::internal::GetCapturedStderr(), "");
    // Every handle is closed on the error path too.
    EXPECT_EQ(H5Fget_obj_count(H5F_OBJ_ALL, H5F_OBJ_ALL), open_before);
    return message;
  };
  auto sets = training_sets(3);
  sets.pop_back();
  EXPECT_HAS(error_for(sets), f + ": dataset 'frame_index' is missing");

  // libhdf5 fails inside H5Dopen2 here (and would print its error stack).
  sets = training_sets(3);
  sets[1].file_type = H5I_INVALID_HID;
  EXPECT_HAS(error_for(sets), f + ": dataset 'pose_3d' cannot be opened as a dataset");

  sets = training_sets(3);
  sets[0].dims = {3, 18, 2};
  sets[0].values.resize(3 * 18 * 2);
  EXPECT_HAS(error_for(sets),
             f + ": dataset 'pose_2d' has shape 3x18x2; expected Nx2x18x2 (frame, camera, joint");
  sets = training_sets(3);
  sets[1].dims = {3, 3, 18};
  EXPECT_HAS(error_for(sets), f + ": dataset 'pose_3d' has shape 3x3x18; expected Nx18x3");
  sets = training_sets(3);
  sets[3].dims = {2, 3};
  EXPECT_HAS(error_for(sets), f + ": dataset 'frame_index' has shape 2x3; expected Nx2");

  sets = training_sets(3);
  sets[1].file_type = H5T_STD_I32LE;
  EXPECT_HAS(error_for(sets),
             f + ": dataset 'pose_3d' has type int32; expected float32 or float64");
  sets = training_sets(3);
  sets[2].file_type = H5Tcopy(H5T_C_S1);
  H5Tset_size(sets[2].file_type, 4);
  EXPECT_HAS(error_for(sets),
             f + ": dataset 'subject_index' has type string; expected an integer type");
  H5Tclose(sets[2].file_type);
  EXPECT_EQ(H5Fget_obj_count(H5F_OBJ_ALL, H5F_OBJ_ALL), 0);
  sets = training_sets(3);
  sets[2].file_type = H5T_IEEE_F32LE;
  sets[2].values[1] = 1.5;
  EXPECT_HAS(error_for(sets), f + ": dataset 'subject_index', frame 1: 1.5");

  // Mismatched N.
  sets = training_sets(3);
  const auto two = training_sets(2);
  sets[1] = two[1];
  EXPECT_HAS(error_for(sets), f + ": the datasets disagree on the number of frames: pose_2d 3, "
                                  "pose_3d 2, subject_index 3, frame_index 3");

  sets = training_sets(3);
  sets[1].values[3 * 18 + 4] = std::nan("");
  EXPECT_HAS(error_for(sets), f + ": dataset 'pose_3d', frame 1: a value is not finite");

  std::ofstream(file) << "not HDF5\n";
  testing::internal::CaptureStderr();
  EXPECT_HAS(error_of([&] { read_egocap_hdf5(f); }), f + ": not an HDF5 file");
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "");
  fs::remove(file);
  EXPECT_HAS(error_of([&] { read_egocap_hdf5(f); }), f + ": cannot open");
}

// ---- EgoCapSource ---------------------------------------------------------------------------

// OCamCalib calibration of a 1280×1024 sensor, centre (row 500.25, column 640.75).
const char* kCalibration = R"(#polynomial coefficients for the DIRECT mapping function

5 -2.8e+02 0.0 1.8e-03 -9.4e-06 4.4e-08

#polynomial coefficients for the inverse mapping function

9 400.5 250.2 -20.1 30.3 10.2 -5.5 2.25 1.5 0.25

#center: "row" and "column", starting from 0 (C convention)

500.25 640.75

#affine parameters "c", "d", "e"

1 0 0

#image size: "height" and "width"

1024 1280
)";

// Left half red, right half blue (BGR).
void write_halves(const fs::path& file, int width, int height) {
  fs::create_directories(file.parent_path());
  cv::Mat image(height, width, CV_8UC3, cv::Scalar(0, 0, 255));
  image.colRange(width / 2, width).setTo(cv::Scalar(255, 0, 0));
  ASSERT_TRUE(cv::imwrite(file.string(), image));
}

// An EgoCap folder: 3 HDF5 rows (subjects 1, 1, 7) with the images of the first; validation
// poses 100, 101, 102, of which 102 has no cam1 2D, with the images of frame 100.
fs::path write_egocap_folder() {
  const fs::path root = scratch("egocap");
  fs::remove_all(root);
  const fs::path calibration = root / "validation_v003_3D" / "cameraCalibration";
  fs::create_directories(calibration);
  std::ofstream(calibration / "stereo_c00_f_calibration.txt") << kCalibration;
  std::ofstream(calibration / "stereo_c01_f_calibration.txt") << kCalibration;
  fs::create_directories(root / "EgoCapDataloader3D");
  write_h5(root / "EgoCapDataloader3D" / "Ego_pose_stereo_cleaned.hdf5", training_sets(3));
  write_halves(root / "training_v000" / "images" / "S1_v000_cam0_frame-0012.jpg", 640, 512);
  write_halves(root / "training_v000" / "images" / "S1_v000_cam1_frame-0030.jpg", 640, 512);
  {
    std::ofstream out(root / "validation_v003_3D" / "dataset3D.mddd");
    out << "Skeletool Motion File V1.0\n";
    for (int f : {100, 101, 102}) {
      out << f;
      for (int j = 0; j < 18; ++j)
        out << " " << 10 * j << " " << -20 * j << " " << 1000 + f;
      out << "\n";
    }
  }
  fs::create_directories(root / "validation_v003_2D");
  std::ofstream(root / "validation_v003_2D" / "dataset.txt")
      << block_2d(1, "./images/S7_v003_cam0_frame-100.jpg", 0)
      << block_2d(2, "./images/S7_v003_cam1_frame-15.jpg", 1)
      << block_2d(3, "./images/S7_v003_cam0_frame-101.jpg", 0)
      << block_2d(4, "./images/S7_v003_cam1_frame-16.jpg", 1)
      << block_2d(5, "./images/S7_v003_cam0_frame-102.jpg", 0)
      << block_2d(6, "./images/S1_v003_cam1_frame-17.jpg", 1);  // another subject's
  const fs::path images = root / "validation_v003_3D" / "images";
  write_halves(images / "franzi_01-cam0" / "frame-100.jpg", 1280, 1024);
  write_halves(images / "franzi_01-cam1" / "frame-15.jpg", 1280, 1024);
  return root;
}

// Row and column of a 64×64 heatmap channel's maximum.
std::pair<long, long> peak_of(const std::vector<float>& maps, size_t channel) {
  const auto begin = maps.begin() + static_cast<long>(channel * 64 * 64);
  const long at = std::max_element(begin, begin + 64 * 64) - begin;
  return {at / 64, at % 64};
}

// Where a sensor pixel lands in the 64×64 heatmaps: scaled to the stored image (`scale`), the
// crop of 1024·scale columns around ⌊cx⌋, resized to 256, divided by 4.
std::pair<long, long> expected_cell(const Eigen::Vector2d& sensor_px, double scale) {
  const double cx = scale * (640.75 + 0.5) - 0.5;
  const double side = 1024 * scale;
  const double x0 = std::floor(cx) - side / 2;
  const double f = 256 / side;
  const double u = scale * (sensor_px.x() + 0.5) - 0.5, v = scale * (sensor_px.y() + 0.5) - 0.5;
  const double uo = f * (u + 0.5 - x0) - 0.5, vo = f * (v + 0.5) - 0.5;
  return {static_cast<long>(std::floor(vo / 4)), static_cast<long>(std::floor(uo / 4))};
}

float normalised(double value_255, int rgb) {
  static const double mean[] = {0.485, 0.456, 0.406}, std[] = {0.229, 0.224, 0.225};
  return static_cast<float>((value_255 / 255 - mean[rgb]) / std[rgb]);
}

TEST(EgoCapSource, ValidationMirrorsTheRightViewsLabels) {
  const fs::path root = write_egocap_folder();
  const fs::path calibration =
      root / "validation_v003_3D" / "cameraCalibration" / "stereo_c00_f_calibration.txt";
  // The crop is centred on column ⌊640.75⌋ (expected_cell assumes it).
  ASSERT_NEAR(load_ocamcalib_txt(calibration.string())->principal_point().x(), 640.75, 1e-9);
  const auto source = EgoCapSource::open(root.string(), "test");
  ASSERT_EQ(source->size(), 2u);
  EXPECT_EQ(source->unannotated(), 1u);  // pose 102: no cam1 frame 17 of S7
  const auto& f = source->frame(0);
  EXPECT_EQ(f.frame, (std::array<int, 2>{100, 15}));
  EXPECT_FALSE(f.flip_right_image);
  EXPECT_HAS(f.image_paths[1], "validation_v003_3D/images/franzi_01-cam1/frame-15.jpg");
  // The right view's left shoulder (2) is the file's right shoulder (6), mirrored.
  const Eigen::Vector2d raw6(2 * (200 + 60 + 1), 2 * (100 + 90));
  EXPECT_EQ(f.joints_px[1][2], Eigen::Vector2d(1280 - raw6.x(), raw6.y()));
  EXPECT_EQ(f.joints_px[0][2], Eigen::Vector2d(2 * (200 + 20), 2 * (100 + 30)));

  const StereoSample s = source->load(0);
  EXPECT_EQ(s.image_size, 256);
  EXPECT_EQ(s.category, "S7");
  EXPECT_EQ(s.id, "S7/frame-100");
  // 18 joints in camera 0's frame, metres, validation z as stored.
  ASSERT_EQ(s.pose_local_m.size(), 18u * 3);
  EXPECT_NEAR(s.pose_local_m[3 * 5 + 0], 0.05, 1e-6);
  EXPECT_NEAR(s.pose_local_m[3 * 5 + 1], -0.1, 1e-6);
  EXPECT_NEAR(s.pose_local_m[3 * 5 + 2], 1.1, 1e-6);
  EXPECT_EQ(s.limb_directions.size(), 16u * 3);
  for (const auto& t : s.targets) {
    EXPECT_EQ(t.joint_heatmaps.size(), 17u * 64 * 64);  // no head
    EXPECT_EQ(t.pe_maps.size(), 2u * 16 * 64 * 64);
  }
  // Heatmap channel 1 = joint 2, at the mirrored label (full-resolution images, not flipped).
  EXPECT_EQ(peak_of(s.targets[1].joint_heatmaps, 1), expected_cell(f.joints_px[1][2], 1.0));
  EXPECT_EQ(peak_of(s.targets[0].joint_heatmaps, 1), expected_cell(f.joints_px[0][2], 1.0));
  // Neither image is flipped: output column 0 is the red left part of both.
  for (int v = 0; v < 2; ++v) {
    const auto& img = s.images[static_cast<size_t>(v)];
    EXPECT_NEAR(img[128 * 256], normalised(255, 0), 0.1) << v;
    EXPECT_NEAR(img[2 * 256 * 256 + 128 * 256], normalised(0, 2), 0.1) << v;
  }
  EXPECT_HAS(error_of([&] { source->load(1); }), "franzi_01-cam0/frame-101.jpg: missing");
  fs::remove_all(root);
}

TEST(EgoCapSource, TrainingFlipsTheRightImageBackAndNegatesZ) {
  const fs::path root = write_egocap_folder();
  const auto source = EgoCapSource::open(root.string(), "train");
  ASSERT_EQ(source->size(), 2u);  // subject 7 is not a training subject
  const auto& f = source->frame(0);
  EXPECT_TRUE(f.flip_right_image);
  EXPECT_HAS(f.image_paths[1], "training_v000/images/S1_v000_cam1_frame-0030.jpg");
  const StereoSample s = source->load(0);
  EXPECT_EQ(s.category, "S1");
  ASSERT_EQ(s.pose_local_m.size(), 18u * 3);
  EXPECT_NEAR(s.pose_local_m[3 * 5 + 0], 0.05, 1e-6);
  EXPECT_NEAR(s.pose_local_m[3 * 5 + 2], -1.0, 1e-6);  // z negated
  // Half-size images: left as stored (red at the left), right flipped back (blue at the left).
  EXPECT_NEAR(s.images[0][128 * 256], normalised(255, 0), 0.1);
  EXPECT_NEAR(s.images[1][128 * 256], normalised(0, 0), 0.1);
  EXPECT_NEAR(s.images[1][2 * 256 * 256 + 128 * 256], normalised(255, 2), 0.1);
  // Labels used as given, scaled to the half-size images: joint 3 (channel 2) per view.
  for (int v = 0; v < 2; ++v) {
    const auto i = static_cast<size_t>(v);
    EXPECT_EQ(peak_of(s.targets[i].joint_heatmaps, 2), expected_cell(f.joints_px[i][3], 0.5)) << v;
  }
  EXPECT_HAS(error_of([&] { source->load(1); }), "S1_v000_cam0_frame-0013.jpg: missing");

  EgoCapSourceOptions only_s7;
  only_s7.train_subjects = {7};
  EXPECT_EQ(EgoCapSource::open(root.string(), "train", only_s7)->size(), 1u);
  EXPECT_THROW(EgoCapSource::open(root.string(), "holdout"), std::invalid_argument);
  fs::remove(root / "validation_v003_3D" / "cameraCalibration" / "stereo_c01_f_calibration.txt");
  EXPECT_HAS(error_of([&] { EgoCapSource::open(root.string(), "train"); }),
             "stereo_c01_f_calibration.txt");
  fs::remove_all(root);
}

}  // namespace
}  // namespace ego3dpose::data
