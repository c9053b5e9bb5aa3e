# colcon reads this file from the directory it runs in (colcon-defaults,
# part of colcon-common-extensions).  colcon stops crawling below the first
# package.xml it finds, and the repository root is itself the ROS package
# `orni`, so the three sub-packages are named as extra base paths: plain
# `colcon list` / `colcon build` / `colcon test` in the repository root then
# see all four packages.  (From another directory, pass the same list:
# colcon build --base-paths <repo> <repo>/orni_msgs <repo>/orni_sim <repo>/orni_control)
list:
  base-paths: [".", "orni_msgs", "orni_sim", "orni_control"]
build:
  base-paths: [".", "orni_msgs", "orni_sim", "orni_control"]
test:
  base-paths: [".", "orni_msgs", "orni_sim", "orni_control"]
info:
  base-paths: [".", "orni_msgs", "orni_sim", "orni_control"]
graph:
  base-paths: [".", "orni_msgs", "orni_sim", "orni_control"]
