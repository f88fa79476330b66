// Block columns visited a batch at a time (gf/core/block_columns.h): the scratch file gives back
// what was written, in batches of the asked size, leaves nothing in its directory, and refuses a
// directory that cannot hold it before writing anything.
#include <gtest/gtest.h>

#include <dirent.h>
#include <sys/stat.h>

#include <string>
#include <vector>

#include "error_message.h"
#include "gf/core/block_columns.h"
#include "gf/core/error.h"
#include "test_support.h"

using namespace gf;

namespace {
int entries(const std::string& dir) {
  int count = 0;
  if (DIR* d = opendir(dir.c_str())) {
    while (dirent* e = readdir(d))
      if (std::string(e->d_name) != "." && std::string(e->d_name) != "..") ++count;
    closedir(d);
  }
  return count;
}
}  // namespace

TEST(ScratchBlockColumns, GiveBackWhatWasWrittenInBatchesAndLeaveNoFile) {
  const std::string dir = test::scratch("block_columns");
  mkdir(dir.c_str(), 0755);
  const Eigen::MatrixXd m = Eigen::MatrixXd::Random(12, 3 * 10);
  {
    ScratchBlockColumns s(dir, 12, 10, 4);
    EXPECT_EQ(entries(dir), 0);  // unlinked at once
    s.append(m.leftCols(9));
    s.append(m.block(0, 9, 12, 6));  // a block with the matrix's stride
    EXPECT_THROW(s.for_each([](Eigen::Index, const Eigen::Ref<const Eigen::MatrixXd>&) {}), Error);  // not all yet
    s.append(m.rightCols(15));
    EXPECT_THROW(s.append(m.leftCols(3)), Error);  // past the end
    std::vector<Eigen::Index> firsts;
    Eigen::MatrixXd back(12, 30);
    s.for_each([&](Eigen::Index first, const Eigen::Ref<const Eigen::MatrixXd>& x) {
      firsts.push_back(first);
      back.middleCols(3 * first, x.cols()) = x;
    });
    EXPECT_EQ(firsts, (std::vector<Eigen::Index>{0, 4, 8}));
    EXPECT_TRUE((back.array() == m.array()).all());
  }
  EXPECT_EQ(entries(dir), 0);
}

TEST(ScratchBlockColumns, RefuseADirectoryTooSmallOrMissingNamingIt) {
  const std::string dir = test::scratch("block_columns_small");
  mkdir(dir.c_str(), 0755);
  // 3e6 rows x 3e7 scalar columns: 720 TB, more than any test machine's disk.
  const std::string message = test::error_message([&] { ScratchBlockColumns(dir, 3'000'000, 10'000'000, 256); });
  EXPECT_NE(message.find(dir), std::string::npos) << message;
  EXPECT_NE(message.find("only"), std::string::npos) << message;
  EXPECT_EQ(entries(dir), 0);
  const std::string missing = test::scratch("no_such_directory");
  const std::string m2 = test::error_message([&] { ScratchBlockColumns(missing, 3, 1, 1); });
  EXPECT_NE(m2.find(missing), std::string::npos) << m2;
}

TEST(MatrixBlockColumns, VisitTheMatrixItselfOnce) {
  const Eigen::MatrixXd m = Eigen::MatrixXd::Random(6, 9);
  const MatrixBlockColumns s(m);
  int calls = 0;
  s.for_each([&](Eigen::Index first, const Eigen::Ref<const Eigen::MatrixXd>& x) {
    ++calls;
    EXPECT_EQ(first, 0);
    EXPECT_EQ(x.data(), m.data());
  });
  EXPECT_EQ(calls, 1);
  EXPECT_EQ(s.block_cols(), 3);
}
